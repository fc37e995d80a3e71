"""Offline evaluation of the predicted trajectories: the pair's two modes against what the target really did.

For every pair-frame (the 1 s windows of :mod:`cpt_predictor.data.frames`) the model gives T's two modes,
``s_pass`` and ``s_yield`` (:class:`~cpt_predictor.pair.pair_model.PairPrediction`): T's arc length along
its merging path at k * dt after the window's last sample, k = 1..N (the utility's dt and horizon).  The
truth is T's observed s along the same path at those times: its samples projected on the zone's merging
path by the same assignment as the case extraction (:func:`cpt_predictor.data.cases.zone_path_tracks`;
a case's own samples stop at the later arrival, the track goes on), so truth and prediction share the
frame of ``s_target``.  The observed future is the prefix of steps while T stays on the path (short
off-path spells bridged as in the extraction, gaps up to :data:`~cpt_predictor.data.cases.MAX_GAP_MS`
interpolated), ending where it leaves the path, the track ends or s jumps back (past the path's end).

Errors are |s_pred - s_true| (m, one dimension: along the path).  At a time t (1, 2, 3 s and the
horizon) on the frames whose future is observed up to t: ADE(t) is the mean error over the steps
k dt <= t, FDE(t) the error at t.  Predictors:

* ``most likely mode``: s_pass if p_pass >= 0.5, else s_yield (the decision of the document);
* ``best of two modes``: min over the two modes, per frame (minADE_2 and minFDE_2, each minimised on
  its own);
* ``mode of the true decision``: the mode the driver took (an upper bound of picking the mode right);
* ``pass mode`` / ``yield mode``: always that mode;
* ``constant velocity``: s_0 + v_0 t with v_0 the window's last speed;
* ``constant acceleration``: a_0 = (v_0 - v_-2) / (2 dt_data) from the last three speed samples, the
  speed held at 0 once it would turn negative (vehicles do not reverse).

Rows are split by the true decision (``passed``: T reached the conflict point first; ``yielded``).
Frames whose utilities could not be computed are left out and counted.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cpt_predictor.data.cases import MAX_GAP_MS, MAX_OFF_PATH_MS, PathTrack, bridge_off_path
from cpt_predictor.data.frames import DT_MS, FrameSet
from cpt_predictor.model.model_file import ModelFile

#: Times (s) of the table, then the horizon if not one of them.
TIMES_S = (1.0, 2.0, 3.0)
#: s going back by more than this (m) from one step to the next ends the observed future (the projection
#: jumped back to the path's start past its end).
MAX_BACKWARD_M = 1.0
PREDICTORS = ("most likely mode", "best of two modes", "mode of the true decision", "pass mode", "yield mode",
              "constant velocity", "constant acceleration")
SPLITS = ("all", "passed", "yielded")
CSV_COLUMNS = ("split", "t_s", "predictor", "frames", "ade_m", "fde_m")

FutureKey = tuple[str, str, int]  # (file, zone_id, target track id)


def observed_future(track: PathTrack, t_now_ms: np.ndarray, step_ms: float, n: int,
                    max_gap_ms: float = MAX_GAP_MS) -> np.ndarray:
    """(F, n) the track's s at t_now + k * step_ms, k = 1..n; NaN from the first step not observed.

    A sample counts if it is on the path (short off-path spells bridged as in the case extraction) with
    a finite s; between two counted samples at most ``max_gap_ms`` apart s is interpolated linearly.
    """
    t = np.asarray(track.t_ms, dtype=float)
    on = bridge_off_path(track.on, track.t_ms, track.s, float(MAX_OFF_PATH_MS)) & np.isfinite(track.s)
    tau = np.asarray(t_now_ms, dtype=float)[:, None] + step_ms * np.arange(1, n + 1)[None, :]
    i = np.searchsorted(t, tau, side="right") - 1  # last sample at or before tau
    i = np.clip(i, 0, len(t) - 1)
    j = np.clip(i + 1, 0, len(t) - 1)
    exact = t[i] == tau
    between = (t[i] < tau) & (t[j] > tau) & on[j] & (t[j] - t[i] <= max_gap_ms)
    ok = on[i] & (exact | between)
    frac = np.where(between, (tau - t[i]) / np.where(t[j] > t[i], t[j] - t[i], 1.0), 0.0)
    s = np.where(ok, track.s[i] + frac * (track.s[j] - track.s[i]), np.nan)
    prev = np.concatenate([np.interp(np.asarray(t_now_ms, dtype=float), t, track.s)[:, None], s[:, :-1]], axis=1)
    ok &= ~(s < prev - MAX_BACKWARD_M)
    ok = np.cumprod(ok, axis=1).astype(bool)  # a prefix: the future ends at its first gap
    return np.where(ok, s, np.nan)


def frame_futures(frames: FrameSet, tracks: dict[FutureKey, PathTrack], step_s: float, n: int) -> np.ndarray:
    """(F, n) T's observed future s of every frame (NaN where not observed, all NaN without its track)."""
    out = np.full((len(frames), n), np.nan)
    keys = list(zip(frames.file.tolist(), frames.zone_id.tolist(), frames.target_id.tolist(), strict=True))
    groups: dict[FutureKey, list[int]] = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    for k, rows in groups.items():
        track = tracks.get(k)
        if track is not None:
            idx = np.asarray(rows)
            out[idx] = observed_future(track, frames.t_ms[idx], step_s * 1000.0, n)
    return out


def frames_and_futures(map_path: str, track_paths: Sequence[str], progress: bool = True
                       ) -> tuple[FrameSet, dict[FutureKey, PathTrack]]:
    """The frames of every case of the track files (as ``evaluate`` extracts them) and each target's path track.

    The same cases as :func:`cpt_predictor.commands.evaluate.frames_from_recordings` (the path assignment is
    computed once per file and reused), plus the merging-path track of every target, keyed by
    (file, zone id, track id), for :func:`frame_futures`.
    """
    from tqdm import tqdm

    from cpt_predictor.data import read_tracks
    from cpt_predictor.data.cases import extract_cases, zone_path_tracks
    from cpt_predictor.data.frames import frames_from_cases
    from cpt_predictor.scene import Scene

    scene = Scene.from_map(map_path)
    cases = []
    tracks: dict[FutureKey, PathTrack] = {}
    for path in tqdm(list(track_paths), desc=f"cases {Path(map_path).stem}", unit="file", disable=not progress):
        table = read_tracks(path)
        name = os.path.basename(path)
        by_zone = {str(z.id): zone_path_tracks(z, table) for z in scene.zones}
        file_cases = extract_cases(scene, table, name, path_tracks_by_zone=by_zone)
        cases.extend(file_cases)
        merging = {(str(z), pt.track_id): pt for z, (m, _) in by_zone.items() for pt in m}
        for c in file_cases:
            tracks[(name, c.zone_id, c.target_id)] = merging[(c.zone_id, c.target_id)]
    return frames_from_cases(cases), tracks


def constant_velocity(s0: np.ndarray, v0: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(F, N) s0 + v0 t."""
    return s0[:, None] + v0[:, None] * times[None, :]


def constant_acceleration(s0: np.ndarray, v0: np.ndarray, a0: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(F, N) s0 + v0 t + a0 t^2 / 2, the speed held at 0 once it reaches it (no reversing)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_stop = np.where((a0 < 0) & (v0 > 0), -v0 / a0, np.inf)
    t = np.minimum(times[None, :], np.where(v0 <= 0, np.where(a0 > 0, np.inf, 0.0), t_stop)[:, None])
    return s0[:, None] + v0[:, None] * t + 0.5 * a0[:, None] * t**2


def baselines(frames: FrameSet, times: np.ndarray) -> dict[str, np.ndarray]:
    """The constant-velocity and constant-acceleration predictions from each window's last samples."""
    s0, v0 = frames.s_T[:, -1], frames.v_T[:, -1]
    a0 = (frames.v_T[:, -1] - frames.v_T[:, -3]) / (2 * DT_MS / 1000.0)
    return {"constant velocity": constant_velocity(s0, v0, times),
            "constant acceleration": constant_acceleration(s0, v0, a0, times)}


@dataclass
class TrajectoryEvaluation:
    """ADE / FDE per (split, time, predictor), and what was evaluated."""

    rows: list[dict[str, Any]]
    frames: int
    dropped: int  # frames whose utilities / modes could not be computed
    observed: dict[float, int] = field(default_factory=dict)  # frames observed up to each time
    dt: float = 0.1
    horizon: int = 30
    notes: list[str] = field(default_factory=list)  # lines after the table (model, data, command)

    def table_lines(self) -> list[str]:
        """The Markdown table: one row per (split, predictor), ADE / FDE at each time."""
        times = sorted({r["t_s"] for r in self.rows})
        by = {(r["split"], r["t_s"], r["predictor"]): r for r in self.rows}
        head = "| split | predictor | " + " | ".join(f"ADE / FDE {_t_label(t, self)}" for t in times) + " |"
        lines = [head, "|" + "---|" * (2 + len(times))]
        for split in SPLITS:
            counts = ", ".join(str(by[(split, t, PREDICTORS[0])]["frames"]) for t in times)
            for k, name in enumerate(PREDICTORS):
                cells = []
                for t in times:
                    r = by.get((split, t, name))
                    cells.append("-" if r is None or not r["frames"] else f"{r['ade_m']:.2f} / {r['fde_m']:.2f}")
                label = f"{split} (frames {counts})" if k == 0 else ""
                lines.append(f"| {label} | {name} | " + " | ".join(cells) + " |")
        return lines

    def lines(self) -> list[str]:
        """The section of the report: what, the table, the counts."""
        return [
            "## Predicted trajectories (the pair's two modes)",
            "",
            f"{self.frames} pair-frames ({self.dropped} without modes left out); T's arc length along its "
            f"merging path, errors in m; modes every {self.dt:g} s for {self.horizon} steps. "
            "Frames per time: those whose future is observed up to it (all / passed / yielded). "
            "See cpt_predictor/evaluation/trajectories.py for the definitions.",
            "",
            *self.table_lines(),
            *([""] + self.notes if self.notes else []),
        ]

    def write(self, out_dir: str | os.PathLike[str]) -> tuple[Path, Path]:
        """``trajectories.md`` and ``trajectories.csv`` (:data:`CSV_COLUMNS`) in ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        md, tidy = out / "trajectories.md", out / "trajectories.csv"
        md.write_text("\n".join(self.lines()) + "\n", encoding="utf-8")
        with open(tidy, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
            w.writeheader()
            w.writerows({k: r[k] for k in CSV_COLUMNS} for r in self.rows)
        return md, tidy


def _t_label(t: float, ev: TrajectoryEvaluation) -> str:
    horizon_s = ev.horizon * ev.dt
    return f"{t:g} s" + (" (horizon)" if math.isclose(t, horizon_s) else "")


def table_times(dt: float, horizon: int) -> list[tuple[float, int]]:
    """(t, steps) of the table: :data:`TIMES_S` within the horizon, then the horizon."""
    out = [(t, int(round(t / dt))) for t in TIMES_S if int(round(t / dt)) <= horizon]
    if not any(k == horizon for _, k in out):
        out.append((horizon * dt, horizon))
    return out


def displacement_errors(pred: np.ndarray, truth: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(ADE, FDE) per frame over the first ``steps`` steps (NaN where the truth is not observed that far)."""
    err = np.abs(pred[:, :steps] - truth[:, :steps])
    return err.mean(axis=1), err[:, steps - 1]


def evaluate_modes(
    frames: FrameSet,
    futures: np.ndarray,
    s_pass: np.ndarray,
    s_yield: np.ndarray,
    p_pass: np.ndarray,
    dt: float,
) -> TrajectoryEvaluation:
    """ADE / FDE of every predictor (:data:`PREDICTORS`) per split and time, from the modes and the futures."""
    n = s_pass.shape[1]
    ok = np.isfinite(p_pass) & np.isfinite(s_pass).all(axis=1) & np.isfinite(s_yield).all(axis=1)
    times = np.arange(1, n + 1) * dt
    base = baselines(frames, times)
    likely = np.where((p_pass >= 0.5)[:, None], s_pass, s_yield)
    true_mode = np.where(frames.label_pass[:, None], s_pass, s_yield)
    preds = {"most likely mode": likely, "mode of the true decision": true_mode, "pass mode": s_pass,
             "yield mode": s_yield, **base}
    rows = []
    observed = {}
    for t, k in table_times(dt, n):
        seen = ok & np.isfinite(futures[:, k - 1])
        observed[t] = int(seen.sum())
        errors = {name: displacement_errors(p, futures, k) for name, p in preds.items()}
        a_p, f_p = errors["pass mode"]
        a_y, f_y = errors["yield mode"]
        errors["best of two modes"] = (np.minimum(a_p, a_y), np.minimum(f_p, f_y))
        for split in SPLITS:
            sel = seen & (True if split == "all" else (frames.label_pass if split == "passed" else ~frames.label_pass))
            for name in PREDICTORS:
                ade, fde = errors[name]
                m = int(sel.sum())
                rows.append({"split": split, "t_s": float(t), "predictor": name, "frames": m,
                             "ade_m": float(ade[sel].mean()) if m else float("nan"),
                             "fde_m": float(fde[sel].mean()) if m else float("nan")})
    return TrajectoryEvaluation(rows=rows, frames=int(ok.sum()), dropped=int((~ok).sum()), observed=observed,
                                dt=dt, horizon=n)


def evaluate_model_trajectories(
    frames: FrameSet,
    tracks: dict[FutureKey, PathTrack],
    model: ModelFile,
    executor: Executor | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> TrajectoryEvaluation:
    """The model's modes on every frame (its utilities, in chunks on ``executor``) against the observed futures."""
    from cpt_predictor.pair.pair_model import mode_dt, predict_from_inputs
    from cpt_predictor.training import frame_inputs

    kwargs = {"progress": progress} if progress is not None else {}
    inputs = frame_inputs(frames, model.utility, executor, **kwargs)
    pred = predict_from_inputs(inputs, model.cpt, model.interaction)
    dt = mode_dt(model)
    futures = frame_futures(frames, tracks, dt, int(model.utility.horizon))
    return evaluate_modes(frames, futures, pred.s_pass, pred.s_yield, pred.p_pass, dt)
