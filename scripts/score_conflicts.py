#!/usr/bin/env python3
"""Score `predict` outputs on RightOfWay conflicts labelled from the map and the tracks alone.

    python scripts/score_conflicts.py MAP.osm --tracks FILE.csv ... --predictions DIR [--folds K]
        [--labels-cache FILE] [--max-lead-s S] [--pairing all|each_side] [--node-pairs]

Labels every pair of cars that both pass a RightOfWay conflict point within 6 s (T, on a yield lanelet,
first = pass; :mod:`cpt_predictor.data.conflict_labels`: the map's routes and the tracks, not the scene's
zones) and matches them to the rows of ``DIR/<track file>.predictions.csv`` by (file, time, target,
interacting vehicle), as an outside harness would.  Prints, by time before the first passage: the
labelled frames, the share with a prediction (coverage), and on those the predictions' success / log
loss next to the TTC rule (from the rows' TTC columns) and "always yield"; the share of frames with
p(true) < 0.01; per pair at 1 / 2 / 3 / 4 s (the frame nearest each, within 0.15 s).

``--folds K``: also the logistic regression of :mod:`cpt_predictor.evaluation.baselines` (the TTCs,
distances and speeds of both at the frame: the rows' s, the tracks' speeds) fitted by recording file,
the sorted files dealt round robin into K folds, each fold's files predicted by the regression fitted
on the other folds' covered labelled frames.  For a cross-validated table, DIR must hold each file's
predictions by a model not trained on it (docs/evaluation.md, "Junctions").

Two readings of the issue's harness (docs/evaluation.md, "Junctions: which frames the harness labels"):
``--max-lead-s S`` keeps only the labelled frames at most S s before the first passage (default 6: "both
pass within 6 s" read as frames within 6 s of it, which reproduces the issue's numbers for the model of its
time on GL 000-003; ``inf``: every frame back to where both are seen, the tables of the first GL session);
``--pairing each_side`` keeps, per target and right-of-way lanelet, only the interacting vehicle passing
last before it and the one passing first after it (the evaluation's cases' pairing; default ``all``:
every vehicle passing within 6 s of the target).
"""

from __future__ import annotations

import argparse
import csv
import pickle
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

BINS = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 6), (6, np.inf), (0, np.inf), (2, np.inf)]
ALWAYS_YIELD_P = 1e-3


def _label(lo: float, hi: float) -> str:
    return "all" if lo == 0 and hi == np.inf else f">= {lo:g} s" if hi == np.inf else f"{lo:g}-{hi:g} s"


def read_predictions(path: Path) -> dict[tuple[int, str, str], tuple[float, float, float, float, float]]:
    """(t_ms, target, interacting) -> (p_pass, ttc_target, ttc_interacting, s_target, s_interacting)."""
    out = {}
    names = ("p_pass", "ttc_target", "ttc_interacting", "s_target", "s_interacting")
    with open(path, newline="") as f:
        rows = csv.reader(f)
        head = next(rows)
        c = {name: head.index(name) for name in ("timestamp_ms", "target_id", "interacting_id", *names)}
        for r in rows:
            out[(int(r[c["timestamp_ms"]]), r[c["target_id"]], r[c["interacting_id"]])] = tuple(
                float(r[c[n]]) for n in names)
    return out


def track_speeds(tracks) -> dict[tuple[str, int], float]:
    """(track id, t_ms) -> speed (m/s) of a track table."""
    speed = np.hypot(tracks.vx, tracks.vy)
    return {(str(i), int(t)): float(v) for i, t, v in zip(tracks.track_id, tracks.timestamp_ms, speed, strict=True)}


def fold_logistic(file_of: np.ndarray, covered: np.ndarray, y: np.ndarray, s_t: np.ndarray, v_t: np.ndarray,
                  s_i: np.ndarray, v_i: np.ndarray, folds: int) -> np.ndarray:
    """Pr(pass) of the logistic baseline on every covered frame, fitted on the other folds' files (nan elsewhere)."""
    from cpt_predictor.evaluation.baselines import LogisticModel
    from cpt_predictor.forecast.fit import file_folds

    def frames(m: np.ndarray) -> SimpleNamespace:
        return SimpleNamespace(s_T=s_t[m, None], v_T=v_t[m, None], s_I=s_i[m, None], v_I=v_i[m, None],
                               label_pass=y[m])

    fold = file_folds(file_of, folds)
    out = np.full(len(y), np.nan)
    for k in np.unique(fold):
        train, test = covered & (fold != k), covered & (fold == k)
        if test.any():
            out[test] = LogisticModel().fit(frames(train)).predict_proba(frames(test))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("map")
    ap.add_argument("--tracks", nargs="+", required=True)
    ap.add_argument("--predictions", required=True, help="predict's output directory")
    ap.add_argument("--folds", type=int, default=0,
                    help="also the logistic regression fitted on K folds of the files (0: no logistic)")
    ap.add_argument("--labels-cache", help="pickle the labels here (and read them from it if it exists)")
    ap.add_argument("--max-lead-s", type=float, default=6.0,
                    help="only the labelled frames at most this many seconds before the first passage (default 6, "
                    "the issue's harness; inf: all)")
    ap.add_argument("--pairing", choices=("all", "each_side"), default="all",
                    help="which interacting vehicles of a target are labelled (data.conflict_labels; default all)")
    ap.add_argument("--node-pairs", action="store_true",
                    help="also score every pair-frame the node publishes, labelled by who reaches its zone's conflict "
                    "point first (issue 17's data.passages)")
    a = ap.parse_args(argv)
    from cpt_predictor.data.tracks import read_tracks

    labels = {}
    cache = Path(a.labels_cache) if a.labels_cache else None
    if cache and cache.exists():
        labels = pickle.loads(cache.read_bytes())

    def key(f: str) -> str:
        return Path(f).name if a.pairing == "all" else f"{Path(f).name}|{a.pairing}"

    missing = [f for f in a.tracks if key(f) not in labels]
    if missing:
        from cpt_predictor.data.conflict_labels import conflict_labels
        from cpt_predictor.scene.map_loading import load_lanelet_map

        lanelet_map = load_lanelet_map(a.map)
        for f in missing:
            labels[key(f)] = conflict_labels(lanelet_map, read_tracks(f), Path(f).name, pairing=a.pairing)
        if cache:
            cache.write_bytes(pickle.dumps(labels))
    frames = []
    for f in a.tracks:
        lab = labels[key(f)]
        m = lab.time_to_first_s <= a.max_lead_s
        frames.append((f, lab.t_ms[m], lab.target_id[m], lab.interacting_id[m], lab.label_pass[m],
                       lab.time_to_first_s[m]))
    n_pairs = len({(f, t, i) for f, _, tt, ii, _, _ in frames for t, i in zip(tt.tolist(), ii.tolist(), strict=True)})
    limit = f", frames at most {a.max_lead_s:g} s before the first passage" if np.isfinite(a.max_lead_s) else ""
    print(f"harness-like labels ({a.pairing} pairs{limit}): {n_pairs} pairs in {len(a.tracks)} files")
    print_tables(*matched(frames, a.predictions, a.folds), a.folds, "time before the first passage")
    if a.node_pairs:
        print()
        print("the node's own pairs (every published pair-frame, labelled by who reaches its zone's conflict point "
              "first):")
        print_tables(*matched(node_pair_frames(a.map, a.tracks), a.predictions, a.folds), a.folds,
                     "time before the first reaches the zone's conflict point")
    return 0


def node_pair_frames(map_path: str, tracks: list[str]) -> list[tuple]:
    """Per track file: (file, t_ms, target, interacting, label_pass, lead s) of the labelled pair-frames the node
    publishes (issue 17's :func:`cpt_predictor.evaluation.nested.node_pairs_of_file`)."""
    from cpt_predictor.evaluation.nested import node_pairs_of_file
    from cpt_predictor.scene.scene import Scene

    scene = Scene.from_map(map_path)
    out = []
    for f in tracks:
        node = node_pairs_of_file(scene, f)
        out.append((f, node.t_ms, node.target_id, node.interacting_id, node.passages.label_pass,
                    node.passages.time_to_passage_s))
    return out


def matched(frames: list[tuple], predictions: str, folds: int) -> tuple:
    """The labelled frames matched to the rows of ``predictions`` (y, lead, covered, p, ttc_t, ttc_i, s_t, s_i,
    v_t, v_i, pair, file) as arrays."""
    from cpt_predictor.data.tracks import read_tracks

    cols: list[list] = [[] for _ in range(12)]
    y, lead, covered, p, ttc_t, ttc_i, s_t, s_i, v_t, v_i, pair, file_of = cols
    for f, t_ms, target, interacting, label_pass, lead_s in frames:
        pred = read_predictions(Path(predictions) / f"{Path(f).stem}.predictions.csv")
        speeds = track_speeds(read_tracks(f)) if folds else {}
        for k in range(len(t_ms)):
            t, tid, iid = int(t_ms[k]), str(target[k]), str(interacting[k])
            row = pred.get((t, tid, iid)) or (np.nan,) * 5
            y.append(bool(label_pass[k]))
            lead.append(float(lead_s[k]))
            covered.append(not np.isnan(row[0]))
            for col, value in zip((p, ttc_t, ttc_i, s_t, s_i), row, strict=True):
                col.append(value)
            v_t.append(speeds.get((tid, t), np.nan))
            v_i.append(speeds.get((iid, t), np.nan))
            pair.append(f"{Path(f).name}/{tid}/{iid}")
            file_of.append(Path(f).name)
    return tuple(np.array(c) for c in cols)


def print_tables(y, lead, covered, p, ttc_t, ttc_i, s_t, s_i, v_t, v_i, pair, file_of, folds: int, lead_name: str
                 ) -> None:
    """The coverage, the success / log loss table by lead time and the per-pair line of every model."""
    from cpt_predictor.evaluation.metrics import log_loss, success_rate
    from cpt_predictor.model.decision import ttc_rule_prob_pass

    models = [("predictions", p)]
    if folds:
        models.append((f"logistic ({folds} folds by file)",
                       fold_logistic(file_of, covered, y, s_t, v_t, s_i, v_i, folds)))
    models += [("TTC rule", np.asarray(ttc_rule_prob_pass(ttc_t, ttc_i), dtype=float)),
               ("always yield", np.full(len(y), ALWAYS_YIELD_P))]
    print(f"{len(y)} labelled frames; coverage {covered.mean():.3f}")
    print(f"success / log loss on the covered frames, by {lead_name}")
    print("| | " + " | ".join(_label(lo, hi) for lo, hi in BINS) + " | p(true) < 0.01 |")
    print("| --- |" + " ---: |" * (len(BINS) + 1))
    sel = [(lead >= lo) & (lead < hi) for lo, hi in BINS]
    print("| labelled frames | " + " | ".join(str(int(m.sum())) for m in sel) + " | |")
    print("| coverage | " + " | ".join(f"{covered[m].mean():.3f}" if m.any() else "-" for m in sel) + " | |")
    yc = y[covered]
    for name, q in models:
        qc = q[covered]
        cells = []
        for m in sel:
            mc = m[covered]
            cells.append(f"{success_rate(yc[mc], qc[mc]):.3f} / {log_loss(yc[mc], qc[mc]):.3f}" if mc.any() else "-")
        low = np.mean(np.where(yc, qc, 1 - qc) < 0.01) if yc.size else np.nan
        print(f"| {name} | " + " | ".join(cells) + f" | {low:.4f} |")
    print("per pair, one covered frame each (success, pairs):")
    picks = {}
    for s in (1, 2, 3, 4):
        pick: dict[str, int] = {}
        for i in np.flatnonzero(covered & (np.abs(lead - s) <= 0.15)):
            if pair[i] not in pick or abs(lead[i] - s) < abs(lead[pick[pair[i]]] - s):
                pick[pair[i]] = i
        picks[s] = np.array(sorted(pick.values()), dtype=int)
    for name, q in models:
        cells = [f"{s} s: {success_rate(y[idx], q[idx]):.3f} (n={len(idx)})" if len(idx) else f"{s} s: -"
                 for s, idx in picks.items()]
        print(f"  {name}: " + ", ".join(cells))


if __name__ == "__main__":
    sys.exit(main())
