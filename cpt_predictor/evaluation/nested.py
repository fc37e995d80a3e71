"""The honest protocol (issue 17): cross-validation grouped by recording file, everything fitted inside the folds.

``cpt-predictor evaluate --nested-by-file`` (:mod:`cpt_predictor.commands.evaluate`):

1. every track file is extracted once (:func:`cpt_predictor.data.extract_file`: interaction cases, their 1 s
   frames, decision-free segments, the route model's samples) and, unless switched off, replayed through the
   node's core (:func:`cpt_predictor.online.offline.replay_tracks`) for the pairs the node publishes, each
   labelled by who reaches the conflict point first (:mod:`cpt_predictor.data.passages`);
2. the files are dealt into ``k`` folds (sorted by name, round robin); for each fold the whole training
   procedure of ``cpt-predictor train`` runs on the other files (:func:`cpt_predictor.training.fit_model`:
   theta by IOC on their decision-free segments, the reaction time on their frames, the decision level, the
   route model on their circulating vehicles), and so do the baselines (the logistic regressions on the
   training files' frames; one more on the training files' node pairs, for the node-pair table);
3. the held-out files' frames and node pairs are predicted by the fold's models (the utilities with the
   fold's theta and reaction time) and pooled over the folds into the tables of
   :mod:`cpt_predictor.evaluation.lead_time`.

Nothing fitted ever sees a frame of a file it is scored on.  The selection inside a fold (the reaction-time
grid, the proximity grid of the paper's model) uses only that fold's training files.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cpt_predictor.data import FileExtraction
from cpt_predictor.data.passages import INTERACTING_LEAVES, PairPassages
from cpt_predictor.evaluation.lead_time import lead_time_rows, per_pair_table, score_table
from cpt_predictor.evaluation.pairs import pair_codes
from cpt_predictor.model.model_file import ModelFile
from cpt_predictor.pair.pair_model import PairWindows, predict_from_inputs

Progress = Callable[[str, int, int], None]


def _no_progress(step: str, done: int, total: int) -> None:
    return None


@dataclass(eq=False)
class NodePairs:
    """The pairs the node publishes for one track file, with their windows and their passage labels."""

    file: str
    zone_id: np.ndarray
    target_id: np.ndarray
    interacting_id: np.ndarray
    t_ms: np.ndarray
    windows: PairWindows | None
    passages: PairPassages

    def __len__(self) -> int:
        return int(self.t_ms.shape[0])

    def labelled(self) -> NodePairs:
        """Only the labelled pair-frames."""
        keep = np.flatnonzero(self.passages.labelled)
        p = self.passages
        return NodePairs(self.file, self.zone_id[keep], self.target_id[keep], self.interacting_id[keep],
                         self.t_ms[keep], None if self.windows is None else self.windows.subset(keep),
                         PairPassages(*(getattr(p, f)[keep] for f in p.__dataclass_fields__)))


def node_pairs_of_file(scene: Any, track_path: str) -> NodePairs:
    """Replay one track file through the node's core; every published pair-frame with its passage label."""
    from cpt_predictor.data import read_tracks
    from cpt_predictor.data.passages import PassageTable, pair_passages
    from cpt_predictor.online.offline import replayed_frames, track_file_name
    from cpt_predictor.online.scene_predictor import predictor_for_zones

    tracks = read_tracks(track_path)
    keys, parts = [], []
    for _, frame_keys, frame_windows in replayed_frames(predictor_for_zones(scene.zones), scene.zones, tracks):
        if frame_windows is not None:
            keys.extend(frame_keys)
            parts.append(frame_windows)
    windows = PairWindows.concat(parts) if parts else None
    labels = pair_passages(PassageTable.from_tracks(scene, tracks), [k.zone_id for k in keys],
                           [k.target_id for k in keys], [k.interacting_id for k in keys], [k.t_ms for k in keys])
    return NodePairs(track_file_name(track_path) + ".csv", np.array([k.zone_id for k in keys], dtype=str),
                     np.array([int(k.target_id) for k in keys], dtype=np.int64),
                     np.array([int(k.interacting_id) for k in keys], dtype=np.int64),
                     np.array([k.t_ms for k in keys], dtype=np.int64), windows, labels).labelled()


@dataclass(eq=False)
class Recording:
    """What one track file gives the protocol."""

    extraction: FileExtraction
    node: NodePairs | None = None


_SCENES: dict[str, Any] = {}


def _recording_task(map_path: str, track_path: str, node: bool) -> Recording:
    from cpt_predictor.data import extract_file
    from cpt_predictor.scene.scene import Scene

    if map_path not in _SCENES:
        _SCENES[map_path] = Scene.from_map(map_path)
    scene = _SCENES[map_path]
    extraction = extract_file(scene, track_path, segments=True, routes=True)
    return Recording(extraction, node_pairs_of_file(scene, track_path) if node else None)


def file_folds(n_files: int, k: int) -> list[np.ndarray]:
    """Test-file indices of each of ``k`` folds: files sorted by name, dealt round robin."""
    if not 2 <= k <= n_files:
        raise ValueError(f"{k} folds need 2 <= k <= {n_files} (the number of files)")
    return [np.arange(i, n_files, k) for i in range(k)]


class _Labelled:
    """Pair windows with labels: what the baselines fit on and predict (FrameSet-like)."""

    def __init__(self, windows: PairWindows, label_pass: np.ndarray) -> None:
        self.s_T, self.v_T, self.s_I, self.v_I = windows.s_T, windows.v_T, windows.s_I, windows.v_I
        self.label_pass = np.asarray(label_pass, dtype=bool)


@dataclass
class NestedResults:
    """Per-frame predictions of every model, pooled over the folds (frames and node pairs), and the timings."""

    frames: Any  # FrameSet of every file
    frame_predictions: dict[str, np.ndarray]
    frame_fold: np.ndarray
    node: NodePairs | None
    node_predictions: dict[str, np.ndarray]
    node_exit_probability: np.ndarray | None
    folds: int
    models: list[ModelFile] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def _predict_windows(windows: PairWindows, model: ModelFile, executor: Executor | None, chunk: int = 2000
                     ) -> Any:
    from cpt_predictor.pair.pair_model import PairInputs, pair_inputs

    parts = [windows.subset(slice(a, min(len(windows), a + chunk))) for a in range(0, len(windows), chunk)]
    if executor is None:
        inputs = [pair_inputs(w, model.utility) for w in parts]
    else:
        inputs = [f.result() for f in [executor.submit(pair_inputs, w, model.utility) for w in parts]]
    return PairInputs.concat(inputs)


def nested_cv(
    map_path: str,
    track_paths: Sequence[str],
    base: ModelFile,
    k: int = 5,
    node_pairs: bool = True,
    executor: Executor | None = None,
    progress: Progress = _no_progress,
    mechanisms: Any = None,
) -> NestedResults:
    """Run the protocol (see the module docstring); ``base`` gives the fixed settings and starting values."""
    from cpt_predictor.data.frames import FrameSet
    from cpt_predictor.evaluation.baselines import LogisticModel, TtcRuleModel
    from cpt_predictor.scene.scene import Scene
    from cpt_predictor.training import SHIPPED_MECHANISMS, fit_model, frame_windows, make_executor, training_data

    mechanisms = mechanisms or SHIPPED_MECHANISMS
    ex = executor or make_executor(1)
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    paths = sorted(str(p) for p in track_paths)
    futures = [ex.submit(_recording_task, str(map_path), p, node_pairs) for p in paths]
    recordings = []
    for i, f in enumerate(futures):
        recordings.append(f.result())
        progress("extract", i + 1, len(futures))
    seconds["extract"] = time.perf_counter() - t0
    exits = {str(z.id): z.circulating_exits for z in Scene.from_map(map_path).zones}
    everything = training_data([r.extraction for r in recordings])
    frames = everything.frames
    frame_file = np.asarray(frames.file)
    names = [r.extraction.file for r in recordings]
    fold_of_file = np.empty(len(names), dtype=np.int64)
    for j, test in enumerate(file_folds(len(names), k)):
        fold_of_file[test] = j
    fold_of = dict(zip(names, fold_of_file.tolist(), strict=True))
    frame_fold = np.array([fold_of[f] for f in frame_file], dtype=np.int64)
    n = len(frames)
    fp: dict[str, np.ndarray] = {m: np.full(n, np.nan) for m in ("cpt", "cpt_without_route", "logistic",
                                                                 "logistic_6", "ttc", "always_yield")}
    node_all = None
    if node_pairs:
        node_all = _concat_node([r.node for r in recordings if r.node is not None])
    nn = 0 if node_all is None else len(node_all)
    npred: dict[str, np.ndarray] = {m: np.full(nn, np.nan) for m in ("cpt", "cpt_without_route", "logistic",
                                                                      "logistic_node", "ttc", "always_yield")}
    node_q = np.full(nn, np.nan)
    node_fold = (np.array([fold_of[f] for f in node_file(node_all)], dtype=np.int64)
                 if node_all is not None else None)
    models = []
    for j in range(k):
        t = time.perf_counter()
        train_idx = np.flatnonzero(fold_of_file != j)
        data = training_data([recordings[i].extraction for i in train_idx])
        result = fit_model(data, base, kind="interactive", executor=ex, exits=exits, mechanisms=mechanisms)
        model = result.model
        models.append(model)
        test = np.flatnonzero(frame_fold == j)
        test_frames = frames.subset(test)
        inputs = _predict_windows(frame_windows(test_frames, exits), model, ex)
        fp["cpt"][test] = _finite(predict_from_inputs(inputs, model.cpt, model.interaction, model.route).p_pass)
        fp["cpt_without_route"][test] = _finite(predict_from_inputs(inputs, model.cpt, model.interaction).p_pass)
        lr = LogisticModel(features="gap").fit(data.frames)
        lr6 = LogisticModel().fit(data.frames)
        fp["logistic"][test] = lr.predict_proba(test_frames)
        fp["logistic_6"][test] = lr6.predict_proba(test_frames)
        fp["ttc"][test] = TtcRuleModel().predict_proba(test_frames)
        fp["always_yield"][test] = 0.0
        if node_all is not None and node_fold is not None:
            te = np.flatnonzero(node_fold == j)
            tr = np.flatnonzero(node_fold != j)
            w = node_all.windows
            assert w is not None
            if te.size:
                tw = w.subset(te)
                node_inputs = _predict_windows(tw, model, ex)
                pred = predict_from_inputs(node_inputs, model.cpt, model.interaction, model.route)
                npred["cpt"][te] = _finite(pred.p_pass)
                node_q[te] = pred.p_interacting_exits
                npred["cpt_without_route"][te] = _finite(
                    predict_from_inputs(node_inputs, model.cpt, model.interaction).p_pass)
                npred["logistic"][te] = lr.predict_proba(tw)
                node_lr = LogisticModel(features="gap").fit(_Labelled(w.subset(tr), node_all.passages.label_pass[tr]))
                npred["logistic_node"][te] = node_lr.predict_proba(tw)
                npred["ttc"][te] = TtcRuleModel().predict_proba(tw)
                npred["always_yield"][te] = 0.0
        seconds[f"fold {j}"] = time.perf_counter() - t
        progress("folds", j + 1, k)
    seconds["total"] = time.perf_counter() - t0
    assert isinstance(frames, FrameSet)
    return NestedResults(frames, fp, frame_fold, node_all, npred, node_q, k, models, seconds)


def node_file(node: NodePairs) -> np.ndarray:
    """The file of every pair-frame of concatenated node pairs."""
    return node.file_per_row if hasattr(node, "file_per_row") else np.full(len(node), node.file)


def _finite(p: np.ndarray) -> np.ndarray:
    """Probabilities with the frames whose utilities failed at 1/2 (they are counted, not dropped)."""
    return np.where(np.isfinite(p), p, 0.5)


def _concat_node(parts: Sequence[NodePairs]) -> NodePairs | None:
    """One :class:`NodePairs` of several files (``file_per_row`` names each row's file)."""
    parts = [p for p in parts if len(p)]
    if not parts:
        return None
    windows = PairWindows.concat([p.windows for p in parts if p.windows is not None])
    pas = [p.passages for p in parts]
    out = NodePairs("", np.concatenate([p.zone_id for p in parts]), np.concatenate([p.target_id for p in parts]),
                    np.concatenate([p.interacting_id for p in parts]), np.concatenate([p.t_ms for p in parts]),
                    windows, PairPassages(*(np.concatenate([getattr(q, f) for q in pas])
                                            for f in pas[0].__dataclass_fields__)))
    out.file_per_row = np.concatenate([np.full(len(p), p.file) for p in parts])  # type: ignore[attr-defined]
    return out


def report_lines(results: NestedResults, meta: dict[str, str] | None = None) -> list[str]:
    """The protocol's report (markdown)."""
    fr = results.frames
    y = np.asarray(fr.label_pass, dtype=bool)
    tta = np.asarray(fr.time_to_arrival_s, dtype=float)
    line = np.where(np.isnan(fr.stop_line_s), -3.0, fr.stop_line_s)
    before_line = fr.s_T[:, -1] < line
    rows = [*lead_time_rows(tta), ("all", np.ones(len(y), bool)),
            (">= 2 s, T before its line", (tta >= 2.0) & before_line)]
    out = [f"# Nested cross-validation by recording file ({results.folds} folds)", ""]
    for key, value in (meta or {}).items():
        out.append(f"* {key}: {value}")
    out += ["", "Cells: accuracy / log loss / share of frames whose true outcome got p < 0.01.", "",
            "## The evaluation's frames (both vehicles reach the conflict point within 6 s)", "",
            f"{len(y)} frames, {int(pair_codes(fr).max()) + 1 if len(y) else 0} pairs, "
            f"{100 * float(np.mean(y)):.1f} % pass; lead time = seconds to the first passage.", ""]
    out += score_table(y, results.frame_predictions, rows, "time to the first passage")
    out += ["", "One frame per pair (the frame closest to the lead time, within 0.05 s), accuracy and log loss "
            "[95 % bootstrap interval over pairs, 1000 resamples]:", ""]
    out += per_pair_table(y, results.frame_predictions, pair_codes(fr), tta)
    node = results.node
    if node is not None and len(node):
        ny = np.asarray(node.passages.label_pass, dtype=bool)
        ntta = np.asarray(node.passages.time_to_passage_s, dtype=float)
        cat = np.asarray(node.passages.category)
        out += ["", "## The pairs the node publishes (`predict`), labelled by who reaches the conflict point first",
                "", f"{len(ny)} labelled pair-frames of {len(np.unique(node_file(node)))} files; categories: "
                + ", ".join(f"{c} {int(np.sum(cat == c))}" for c in np.unique(cat)) + ".", ""]
        w = node.windows
        n_before = np.zeros(len(ny), bool)
        if w is not None:
            n_line = np.where(np.isnan(w.stop_line_s), -3.0, w.stop_line_s)
            n_before = (ntta >= 2.0) & (w.s_T[:, -1] < n_line)
        crow = [(c, cat == c) for c in np.unique(cat)] + [("all", np.ones(len(ny), bool)),
                                                        (">= 2 s, T before its line", n_before)]
        out += score_table(ny, results.node_predictions, crow, "category")
        out += ["", "By time to the first passage (all labelled pairs):", ""]
        out += score_table(ny, results.node_predictions, lead_time_rows(ntta), "time to the first passage")
        pair = np.unique(np.column_stack([np.unique(node_file(node), return_inverse=True)[1].reshape(-1),
                                          np.unique(node.zone_id, return_inverse=True)[1].reshape(-1),
                                          node.target_id, node.interacting_id]), axis=0, return_inverse=True)[1]
        out += ["", "One pair-frame per pair (closest to the lead time, within 0.05 s) [95 % bootstrap over pairs]:",
                ""]
        out += per_pair_table(ny, results.node_predictions, pair.reshape(-1), ntta)
        leaves = cat == INTERACTING_LEAVES
        out += ["", "The interacting vehicle leaves its path before the conflict point, by time to the target's "
                "passage:", ""]
        out += score_table(ny[leaves], {k: v[leaves] for k, v in results.node_predictions.items()},
                           lead_time_rows(ntta[leaves]), "time to the first passage")
    out += ["", "Timing: " + ", ".join(f"{k} {v:.0f} s" for k, v in results.seconds.items())]
    return out


def write_results(results: NestedResults, out_dir: str | Path, meta: dict[str, str] | None = None) -> Path:
    """``report.md`` and the per-frame predictions (``frames.csv.gz``, ``node_pairs.csv.gz``) in ``out_dir``."""
    import gzip

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = out / "report.md"
    report.write_text("\n".join(report_lines(results, meta)) + "\n", encoding="utf-8")
    fr = results.frames
    names = list(results.frame_predictions)
    with gzip.open(out / "frames.csv.gz", "wt", encoding="utf-8") as f:
        f.write("file,zone_id,target_id,interacting_id,timestamp_ms,fold,label_pass,time_to_passage_s,"
                + ",".join(names) + "\n")
        for i in range(len(fr)):
            f.write(f"{fr.file[i]},{fr.zone_id[i]},{fr.target_id[i]},{fr.interacting_id[i]},{fr.t_ms[i]},"
                    f"{results.frame_fold[i]},{int(fr.label_pass[i])},{fr.time_to_arrival_s[i]:.1f},"
                    + ",".join(f"{results.frame_predictions[n][i]:.6g}" for n in names) + "\n")
    node = results.node
    if node is not None and len(node):
        names = list(results.node_predictions)
        files = node_file(node)
        p = node.passages
        q = results.node_exit_probability
        with gzip.open(out / "node_pairs.csv.gz", "wt", encoding="utf-8") as f:
            w = node.windows
            f.write("file,zone_id,target_id,interacting_id,timestamp_ms,category,label_pass,time_to_passage_s,"
                    "s_target,stop_line_s,p_interacting_exits," + ",".join(names) + "\n")
            for i in range(len(node)):
                f.write(f"{files[i]},{node.zone_id[i]},{node.target_id[i]},{node.interacting_id[i]},{node.t_ms[i]},"
                        f"{p.category[i]},{int(p.label_pass[i])},{p.time_to_passage_s[i]:.1f},"
                        f"{(w.s_T[i, -1] if w is not None else float('nan')):.3f},"
                        f"{(w.stop_line_s[i] if w is not None else float('nan')):.3f},"
                        f"{(q[i] if q is not None else float('nan')):.6g},"
                        + ",".join(f"{results.node_predictions[n][i]:.6g}" for n in names) + "\n")
    return report
