"""Offline evaluation of the predicted trajectories: the pair's two modes against what the target really did.

For every pair-frame (the 1 s windows of :mod:`cpt_predictor.data.frames`) the modes are T's arc length
along its merging path at k * dt after the window's last sample (:mod:`cpt_predictor.forecast.driver_model`:
each decision's driver model from T's present state; dt 0.1 s here, up to :data:`MAP_TIMES_S`'s 15 s).  Two
truths:

* **along the path** (as the modes are made): T's observed s on the same path at those times, its samples
  projected on the zone's merging path by the same assignment as the case extraction
  (:func:`cpt_predictor.data.cases.zone_path_tracks`), so truth and prediction share the frame of
  ``s_target``.  The observed future is the prefix of steps while T stays on the path (short off-path
  spells bridged as in the extraction, gaps up to :data:`~cpt_predictor.data.cases.MAX_GAP_MS` interpolated),
  ending where it leaves the path (20 m past the conflict point), the track ends or s jumps back.  Errors
  |s_pred - s_true| (m); times :data:`TIMES_S`.
* **on the map**: T's recorded position (x, y) at those times, as long as its track goes on; the
  prediction is the point at s_pred on the zone's merging path extended along the map's lanes
  (:func:`cpt_predictor.formats.modes.forecast_paths`, what the node publishes).  Errors are Euclidean (m)
  and include T's lateral offset from the path and its turning off the ring; times :data:`MAP_TIMES_S`.
  The **miss rate** at :data:`MISS_TIME_S` follows the INTERACTION prediction challenge (INTERPRET,
  github.com/interaction-dataset/INTERPRET_challenge_single-agent, README, "MR"): the error at the final
  step, rotated into the recorded heading of T there, is a miss if its lateral part exceeds 1 m or its
  longitudinal part exceeds 1 m (v < 1.4 m/s), 1 + (v - 1.4) / (11 - 1.4) m (1.4 <= v <= 11 m/s) or 2 m
  (v > 11 m/s), v T's recorded speed there (:func:`longitudinal_threshold`); the best of two modes misses
  if both do.  It is scored on the frames whose recorded position at 3 s exists (the map table's 3 s column:
  also those where T has left its merging path by then).

At a time t on the frames whose future is observed up to t: ADE(t) is the mean error over the steps
k dt <= t, FDE(t) the error at t.  Predictors:

* ``most likely mode``: the pass mode if p_pass >= 0.5, else the yield mode (the decision of the document);
* ``best of two modes``: min over the two modes, per frame (minADE_2 and minFDE_2, each minimised on
  its own);
* ``mode of the true decision``: the mode the driver took (an upper bound of picking the mode right);
* ``pass mode`` / ``yield mode``: always that mode;
* ``constant velocity``: s_0 + v_0 t with v_0 the window's last speed;
* ``constant acceleration``: a_0 = (v_0 - v_-2) / (2 dt_data) from the last three speed samples, the
  speed held at 0 once it would turn negative (vehicles do not reverse);
* ``outcome trajectories (before)``: the most likely of the utility's two outcome trajectories
  (``PairPrediction.s_pass`` / ``s_yield``, the modes published before issue 17; within the utility's
  horizon only).

The mode drivers are fitted by cross-validation over recording files (:func:`evaluate_model_trajectories`,
:func:`cpt_predictor.forecast.fit.cross_validated_modes`): every frame's modes come from drivers fitted
without its file.  The decision probability p_pass is the model file's (``--model``).  Rows are split by
the true decision (``passed``: T reached the conflict point first; ``yielded``).  Frames whose utilities
could not be computed are left out and counted.  The futures are read from the recordings by
:mod:`cpt_predictor.evaluation.observed_futures`.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cpt_predictor.data.frames import DT_MS, FrameSet
from cpt_predictor.evaluation.observed_futures import TrajectoryData, frame_futures, frame_positions
from cpt_predictor.model.model_file import ModelFile

#: Times (s) of the along-path table (5 s: most futures are still on the zone's path, which ends 20 m past
#: the conflict point).
TIMES_S = (1.0, 2.0, 3.0, 5.0)
#: Times (s) of the map table, the last one the published modes' default horizon.
MAP_TIMES_S = (1.0, 2.0, 3.0, 5.0, 10.0, 15.0)
#: The miss rate's time (s): the INTERACTION challenge's 3 s horizon.
MISS_TIME_S = 3.0
#: Step (s) of the evaluated modes: the data's.
EVAL_STEP_S = DT_MS / 1000.0
PREDICTORS = ("most likely mode", "best of two modes", "mode of the true decision", "pass mode", "yield mode",
              "constant velocity", "constant acceleration", "outcome trajectories (before)")
#: The map table's reference row: T's own observed s, mapped as the modes are (what no along-path forecast
#: beats: the path's lateral error); along the merging path only, so within 5 s.
OBSERVED_ON_PATH = "observed s on the path"
SPLITS = ("all", "passed", "yielded")
METRICS = ("path", "map")
CSV_COLUMNS = ("metric", "split", "t_s", "predictor", "frames", "ade_m", "fde_m", "miss_rate")

def longitudinal_threshold(speed: np.ndarray) -> np.ndarray:
    """The INTERACTION challenge's longitudinal miss threshold (m) at the recorded speed (m/s): 1 below 1.4 m/s,
    1 + (v - 1.4) / (11 - 1.4) up to 11 m/s, 2 above."""
    v = np.asarray(speed, dtype=float)
    return np.where(v < 1.4, 1.0, np.where(v > 11.0, 2.0, 1.0 + (v - 1.4) / (11.0 - 1.4)))


#: The challenge's lateral miss threshold (m).
LATERAL_THRESHOLD_M = 1.0


def misses(px: np.ndarray, py: np.ndarray, x: np.ndarray, y: np.ndarray, psi: np.ndarray, speed: np.ndarray
           ) -> np.ndarray:
    """(F,) True where the predicted point (px, py) misses the recorded one (x, y) by the challenge's rule:
    the error rotated into the recorded heading ``psi`` beyond 1 m laterally or :func:`longitudinal_threshold`
    longitudinally."""
    dx, dy = px - x, py - y
    lon = dx * np.cos(psi) + dy * np.sin(psi)
    lat = -dx * np.sin(psi) + dy * np.cos(psi)
    return (np.abs(lat) > LATERAL_THRESHOLD_M) | (np.abs(lon) > longitudinal_threshold(speed))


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
    """ADE / FDE (and the miss rate) per (metric, split, time, predictor), and what was evaluated."""

    rows: list[dict[str, Any]]
    frames: int
    dropped: int  # frames whose utilities / modes could not be computed
    observed: dict[float, int] = field(default_factory=dict)  # frames observed along the path up to each time
    dt: float = EVAL_STEP_S
    horizon: int = 0  # steps of the evaluated modes
    notes: list[str] = field(default_factory=list)  # lines after the tables (model, data, command)
    fold_parameters: list[Any] = field(default_factory=list)  # the cross-validation folds' ModeParameters

    def table_lines(self, metric: str = "path") -> list[str]:
        """The Markdown table of one metric: a row per (split, predictor), ADE / FDE at each time, and the miss
        rate at :data:`MISS_TIME_S` (on the map, whichever the table)."""
        times = sorted({r["t_s"] for r in self.rows if r["metric"] == metric})
        by = {(r["metric"], r["split"], r["t_s"], r["predictor"]): r for r in self.rows}
        miss = any(r["metric"] == "map" and r["t_s"] == MISS_TIME_S for r in self.rows)
        head = ("| split | predictor | " + " | ".join(f"ADE / FDE {t:g} s" for t in times)
                + (f" | miss rate {MISS_TIME_S:g} s |" if miss else " |"))
        lines = [head, "|" + "---|" * (2 + len(times) + miss)]
        for split in SPLITS:
            counts = ", ".join(str(by[(metric, split, t, PREDICTORS[0])]["frames"]) for t in times)
            names = [*PREDICTORS, *([OBSERVED_ON_PATH] if metric == "map" else [])]
            for k, name in enumerate(names):
                cells = []
                for t in times:
                    r = by.get((metric, split, t, name))
                    cells.append("-" if r is None or not r["frames"] or not math.isfinite(r["ade_m"])
                                 else f"{r['ade_m']:.2f} / {r['fde_m']:.2f}")
                if miss:
                    r = by.get(("map", split, MISS_TIME_S, name))
                    rate = math.nan if r is None else r["miss_rate"]
                    cells.append(f"{100 * rate:.1f} %" if math.isfinite(rate) else "-")
                label = f"{split} (frames {counts})" if k == 0 else ""
                lines.append(f"| {label} | {name} | " + " | ".join(cells) + " |")
        return lines

    def lines(self) -> list[str]:
        """The section of the report: what, the two tables, the counts."""
        return [
            "## Predicted trajectories (the pair's two modes)",
            "",
            f"{self.frames} pair-frames ({self.dropped} without modes left out); modes every {self.dt:g} s for "
            f"{self.horizon} steps. Frames per time: those whose future is observed up to it (all / passed / "
            "yielded). See cpt_predictor/evaluation/trajectories.py for the definitions.",
            "",
            "Along the merging path (|s_pred - s_true|, m; the miss rate on the map, INTERACTION's rule):",
            "",
            *self.table_lines("path"),
            "",
            "On the map (Euclidean, m; the modes on the merging path extended along the map's lanes):",
            "",
            *self.table_lines("map"),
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


def table_times(dt: float, horizon: int, times: Sequence[float] = TIMES_S) -> list[tuple[float, int]]:
    """(t, steps) of a table: ``times`` within the horizon, then the horizon if not one of them."""
    out = [(t, int(round(t / dt))) for t in times if int(round(t / dt)) <= horizon]
    if not any(k == horizon for _, k in out):
        out.append((horizon * dt, horizon))
    return out


def displacement_errors(pred: np.ndarray, truth: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(ADE, FDE) per frame over the first ``steps`` steps (NaN where the truth is not observed that far)."""
    err = np.abs(pred[:, :steps] - truth[:, :steps])
    return err.mean(axis=1), err[:, steps - 1]


class MapTruth(NamedTuple):
    """T's recorded map state at the modes' steps ((F, n) each), each frame's forecast path (by zone id) and
    T's present lateral offset from it ((F,), carried along the modes as the node does)."""

    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    speed: np.ndarray
    paths: dict[str, Any]
    d_now: np.ndarray | None = None


def _split_rows(metric: str, t: float, errors: dict[str, tuple[np.ndarray, np.ndarray]], seen: np.ndarray,
                label_pass: np.ndarray, missed: dict[str, np.ndarray] | None) -> list[dict[str, Any]]:
    rows = []
    for split in SPLITS:
        sel = seen & (True if split == "all" else (label_pass if split == "passed" else ~label_pass))
        for name in (*PREDICTORS, OBSERVED_ON_PATH):
            if name not in errors:
                continue
            ade, fde = errors[name]
            m = int((sel & np.isfinite(fde)).sum())
            keep = sel & np.isfinite(fde)
            rows.append({"metric": metric, "split": split, "t_s": float(t), "predictor": name, "frames": m,
                         "ade_m": float(ade[keep].mean()) if m else math.nan,
                         "fde_m": float(fde[keep].mean()) if m else math.nan,
                         "miss_rate": float(missed[name][keep].mean()) if m and missed is not None and name in missed
                         else math.nan})
    return rows


def _map_points(s: np.ndarray, zone_ids: np.ndarray, paths: dict[str, Any], d_now: np.ndarray | None, dt: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) (F, n) of arc lengths ``s`` on each frame's zone path, as the node maps its modes
    (:func:`cpt_predictor.formats.modes.mode_points`; NaN for a zone without a path)."""
    from cpt_predictor.formats.modes import mode_points

    x, y = np.full(s.shape, np.nan), np.full(s.shape, np.nan)
    for zone in np.unique(zone_ids):
        rows = np.flatnonzero(zone_ids == zone)
        path = paths.get(str(zone))
        if path is None:
            continue
        si = s[rows]
        xy = mode_points(path, si, None if d_now is None else d_now[rows], dt)
        bad = ~np.isfinite(si)
        x[rows] = np.where(bad, np.nan, xy[..., 0])
        y[rows] = np.where(bad, np.nan, xy[..., 1])
    return x, y


def evaluate_modes(
    frames: FrameSet,
    futures: np.ndarray,
    s_pass: np.ndarray,
    s_yield: np.ndarray,
    p_pass: np.ndarray,
    dt: float,
    outcomes: tuple[np.ndarray, np.ndarray] | None = None,
    truth: MapTruth | None = None,
) -> TrajectoryEvaluation:
    """ADE / FDE of every predictor (:data:`PREDICTORS`) per split and time, from the modes and the futures.

    ``futures``: (F, >= n) T's observed s along the path at k dt; ``s_pass`` / ``s_yield`` (F, n) the modes;
    ``outcomes``: the utility's two outcome trajectories (F, N <= n), the ``outcome trajectories (before)``
    row; ``truth``: T's recorded map states at the same steps, for the map table and the miss rate.
    """
    n = s_pass.shape[1]
    ok = np.isfinite(p_pass) & np.isfinite(s_pass).all(axis=1) & np.isfinite(s_yield).all(axis=1)
    times = np.arange(1, n + 1) * dt
    base = baselines(frames, times)
    likely = (p_pass >= 0.5)[:, None]
    preds = {"most likely mode": np.where(likely, s_pass, s_yield),
             "mode of the true decision": np.where(frames.label_pass[:, None], s_pass, s_yield),
             "pass mode": s_pass, "yield mode": s_yield, **base}
    n_before = 0
    if outcomes is not None and outcomes[0].shape[1] > 0:
        n_before = min(n, outcomes[0].shape[1])
        before = np.full((len(frames), n), np.nan)
        before[:, :n_before] = np.where(likely, outcomes[0][:, :n_before], outcomes[1][:, :n_before])
        preds["outcome trajectories (before)"] = before
    futures = futures[:, :n] if futures.shape[1] >= n else np.pad(futures, ((0, 0), (0, n - futures.shape[1])),
                                                                   constant_values=np.nan)
    rows: list[dict[str, Any]] = []
    observed = {}
    for t, k in [(t, k) for t, k in table_times(dt, n, TIMES_S) if t in TIMES_S]:
        seen = ok & np.isfinite(futures[:, k - 1])
        observed[t] = int(seen.sum())
        errors = {name: displacement_errors(p, futures, k) for name, p in preds.items()
                  if name != "outcome trajectories (before)" or k <= n_before}
        errors["best of two modes"] = tuple(np.minimum(a, b) for a, b in
                                            zip(errors["pass mode"], errors["yield mode"], strict=True))
        rows += _split_rows("path", t, errors, seen, frames.label_pass, None)
    if truth is not None:
        rows += _map_rows(frames, preds, futures, truth, ok, dt, n, n_before)
    return TrajectoryEvaluation(rows=rows, frames=int(ok.sum()), dropped=int((~ok).sum()), observed=observed,
                                dt=dt, horizon=n)


def _map_rows(frames: FrameSet, preds: dict[str, np.ndarray], futures: np.ndarray, truth: MapTruth, ok: np.ndarray,
              dt: float, n: int, n_before: int) -> list[dict[str, Any]]:
    """The map table's rows (Euclidean errors on the forecast paths) and the miss rate at MISS_TIME_S."""
    steps = table_times(dt, n, MAP_TIMES_S)
    ks = [k for _, k in steps]
    per: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {}
    at_miss: dict[str, np.ndarray] = {}
    k_miss = int(round(MISS_TIME_S / dt))
    preds = {**preds, OBSERVED_ON_PATH: futures}
    for name, s in preds.items():
        x, y = _map_points(s, frames.zone_id, truth.paths, truth.d_now, dt)
        err = np.hypot(x - truth.x[:, :n], y - truth.y[:, :n])
        cum = np.cumsum(np.where(np.isfinite(err), err, 0.0), axis=1)
        limit = n_before if name == "outcome trajectories (before)" else n
        per[name] = {k: (cum[:, k - 1] / k + np.where(np.isfinite(err[:, :k]).all(axis=1), 0.0, np.nan), err[:, k - 1])
                     for k in ks if k <= limit}
        if k_miss <= limit:
            at_miss[name] = misses(x[:, k_miss - 1], y[:, k_miss - 1], truth.x[:, k_miss - 1], truth.y[:, k_miss - 1],
                                   truth.psi[:, k_miss - 1], truth.speed[:, k_miss - 1])
    if "pass mode" in at_miss and "yield mode" in at_miss:
        at_miss["best of two modes"] = at_miss["pass mode"] & at_miss["yield mode"]
    rows: list[dict[str, Any]] = []
    for t, k in steps:
        errors = {name: e[k] for name, e in per.items() if k in e}
        errors["best of two modes"] = tuple(np.minimum(a, b) for a, b in
                                            zip(errors["pass mode"], errors["yield mode"], strict=True))
        seen = ok & np.isfinite(truth.x[:, k - 1])
        rows += _split_rows("map", t, errors, seen, frames.label_pass, at_miss if k == k_miss else None)
    return rows


def mode_fit_data(frames: FrameSet, futures: np.ndarray, dt: float) -> Any:
    """The :class:`~cpt_predictor.forecast.fit.ModeFitData` of the frames (the group of a frame: its file)."""
    from cpt_predictor.forecast.driver_model import clear_time, present_state
    from cpt_predictor.forecast.fit import ModeFitData

    s0, v0, a0 = present_state(frames.s_T, frames.v_T, DT_MS / 1000.0)
    return ModeFitData(s0, v0, a0, clear_time(frames.s_I[:, -1], frames.v_I[:, -1]), frames.label_pass, futures,
                       dt, frames.file)


def evaluate_model_trajectories(
    data: TrajectoryData,
    model: ModelFile,
    executor: Executor | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    folds: int = 5,
    horizon_s: float = max(MAP_TIMES_S),
) -> TrajectoryEvaluation:
    """The modes of every frame against its futures: drivers cross-validated by file (``folds`` >= 2 and at
    least two files), or the model file's mode parameters (``folds`` 0, or one file), with the model's p_pass
    (its utilities, in chunks on ``executor``).
    """
    from cpt_predictor.forecast.driver_model import mode_positions
    from cpt_predictor.forecast.fit import cross_validated_modes
    from cpt_predictor.model.model_file import mode_parameters
    from cpt_predictor.pair.pair_model import predict_from_inputs
    from cpt_predictor.training import frame_inputs

    frames = data.frames
    kwargs = {"progress": progress} if progress is not None else {}
    inputs = frame_inputs(frames, model.utility, executor, **kwargs)
    pred = predict_from_inputs(inputs, model.cpt, model.interaction)
    dt = EVAL_STEP_S
    n = int(round(horizon_s / dt))
    futures = frame_futures(frames, data.tracks, dt, max(n, int(round(max(TIMES_S) / dt))))
    fit_data = mode_fit_data(frames, futures, dt)
    fitted: list[Any] = []
    if folds >= 2 and len(set(frames.file.tolist())) >= 2:  # one recording: nothing to hold out
        s_pass, s_yield, fitted = cross_validated_modes(fit_data, dt, n, folds=folds, executor=executor)
    else:
        s_pass, s_yield = mode_positions(fit_data.s0, fit_data.v0, fit_data.a0, fit_data.t_clear,
                                         mode_parameters(model), dt, n)
    x, y, psi, speed = frame_positions(frames, data.positions, dt, n)
    x0, y0, _, _ = frame_positions(frames, data.positions, 0.0, 1)  # the present (step 0)
    from cpt_predictor.formats.modes import lateral_offsets

    d_now = lateral_offsets(data.paths, frames.zone_id, np.column_stack([x0[:, 0], y0[:, 0]]), frames.s_T[:, -1])
    outcomes = None
    if np.shape(pred.s_pass)[1] and math.isclose(float(model.utility.dt), dt):
        outcomes = (np.asarray(pred.s_pass, dtype=float), np.asarray(pred.s_yield, dtype=float))
    ev = evaluate_modes(frames, futures, s_pass, s_yield, pred.p_pass, dt, outcomes,
                        MapTruth(x, y, psi, speed, data.paths, d_now))
    ev.fold_parameters = fitted
    return ev
