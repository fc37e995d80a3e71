"""Fitting the mode drivers to what real drivers did, and cross-validating the fit by recording file.

Each decision's driver (:mod:`.driver_model`) is fitted on the frames whose target took that decision: the
pass driver on the passing tracks, the yield driver (with its obstacle and release headway) on the yielding
tracks.  The loss is the trajectory table's own: per frame, the mean absolute error of T's arc length along
its path over the steps up to ``horizon_s`` (ADE) plus half the error at ``horizon_s`` (FDE), averaged over
the frames whose future is observed that far -- least absolute deviations, robust to the few tracks whose
projection jumps.  Minimised by Powell's method within :data:`~cpt_predictor.model.mode_parameters.RANGES`
(scipy), from the given start (default :data:`FIT_START`, which no data shaped), on at most ``max_frames``
frames per decision (a seeded subsample: the loss is a mean, 8000 frames fix it to ~1 %).

:func:`cross_validated_modes` is the honest score: folds of whole recording files, each fold's modes from
the drivers fitted on the other folds' files only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from cpt_predictor.forecast.driver_model import FloatArray, driver_positions
from cpt_predictor.model.mode_parameters import (
    PASS_KEYS,
    RANGES,
    YIELD_KEYS,
    DriverParameters,
    ModeParameters,
)

#: The yield driver's free parameters (its driver's, then the obstacle's and the release's).  Its comfortable
#: deceleration b stays at the start's (:data:`FIT_START`'s 1.5 m/s^2): with the
#: obstacle's place and the jam gap free it is not identified on FT (fitted free: the same loss to 0.1 %).
YIELD_FREE = (*(k for k in YIELD_KEYS if k != "comfort_decel"), "obstacle_s", "release_headway_s")
PASS_FREE = PASS_KEYS
#: Where every fit starts, independent of any data (so that a cross-validation fold starts from nothing its
#: held-out files shaped): the IDM's usual values (Treiber and Kesting, *Traffic Flow Dynamics*, 2013, table
#: 11.2: a = 1 m/s^2, b = 1.5 m/s^2, T = 1 s, s_0 = 2 m), the utility's v_traffic 8 m/s, tau 1 s, the yield
#: mode's obstacle at the conflict point and released when I has left the zone.
NEUTRAL_DRIVER = DriverParameters(desired_speed=8.0, max_accel=1.0, relax_time_s=1.0, comfort_decel=1.5,
                                  time_headway_s=1.0, jam_gap_m=2.0)
FIT_START = ModeParameters(pass_driver=NEUTRAL_DRIVER, yield_driver=NEUTRAL_DRIVER, obstacle_s=0.0,
                           release_headway_s=0.0)
#: Weight of the FDE term in the loss (ADE + FDE_WEIGHT * FDE).
FDE_WEIGHT = 0.5
MAX_FRAMES = 8000


@dataclass(frozen=True)
class ModeFitData:
    """What the fit needs of F frames: T's present state, I's clearing time, the decision and the observed future.

    ``future`` (F, n): T's observed s at k * dt, k = 1..n (NaN where not observed); ``group`` (F,): the
    recording file of each frame (the cross-validation's unit).
    """

    s0: FloatArray
    v0: FloatArray
    a0: FloatArray
    t_clear: FloatArray
    label_pass: np.ndarray
    future: FloatArray
    dt: float
    group: np.ndarray

    def subset(self, index: np.ndarray) -> ModeFitData:
        """The frames selected by ``index``."""
        return dataclasses.replace(self, **{f: getattr(self, f)[index] for f in
                                            ("s0", "v0", "a0", "t_clear", "label_pass", "future", "group")})

    def __len__(self) -> int:
        return int(self.s0.shape[0])


def _driver(values: dict[str, float], base: DriverParameters) -> DriverParameters:
    return dataclasses.replace(base, **{k: v for k, v in values.items() if k in YIELD_KEYS})


def mode_loss(pred: FloatArray, future: FloatArray) -> float:
    """ADE + FDE_WEIGHT * FDE over the frames (rows all observed), errors |s_pred - s_true|."""
    err = np.abs(pred - future)
    return float(err.mean() + FDE_WEIGHT * err[:, -1].mean())


def _fit_one(data: ModeFitData, rows: np.ndarray, free: Sequence[str], start: ModeParameters, yielding: bool,
             horizon: int, maxiter: int) -> tuple[ModeParameters, float]:
    """Powell on one decision's free parameters; returns the parameters and the loss at the optimum."""
    base = start.yield_driver if yielding else start.pass_driver
    x0 = np.array([getattr(start, k) if k in ("obstacle_s", "release_headway_s") else getattr(base, k) for k in free])
    lo = np.array([RANGES[k][0] for k in free])
    hi = np.array([RANGES[k][1] for k in free])
    x0 = np.clip(x0, lo, hi)
    fut = data.future[rows, :horizon]
    s0, v0, a0, t_clear = data.s0[rows], data.v0[rows], data.a0[rows], data.t_clear[rows]

    def params(x: np.ndarray) -> ModeParameters:
        values = dict(zip(free, np.clip(x, lo, hi).tolist(), strict=True))
        driver = _driver(values, base)
        if yielding:
            return dataclasses.replace(start, yield_driver=driver,
                                       obstacle_s=values.get("obstacle_s", start.obstacle_s),
                                       release_headway_s=values.get("release_headway_s", start.release_headway_s))
        return dataclasses.replace(start, pass_driver=driver)

    def loss(x: np.ndarray) -> float:
        p = params(x)
        if yielding:
            pred = driver_positions(s0, v0, a0, p.yield_driver, p.max_decel, data.dt, horizon,
                                    obstacle_s=p.obstacle_s, release_s=t_clear + p.release_headway_s)
        else:
            pred = driver_positions(s0, v0, a0, p.pass_driver, p.max_decel, data.dt, horizon)
        return mode_loss(pred, fut)

    res = minimize(loss, x0, method="Powell", bounds=list(zip(lo, hi, strict=True)),
                   options={"maxiter": maxiter, "xtol": 1e-3, "ftol": 1e-6})
    return params(res.x), float(res.fun)


def fit_modes(data: ModeFitData, horizon_s: float = 3.0, start: ModeParameters | None = None,
              max_frames: int = MAX_FRAMES, seed: int = 0, maxiter: int = 20
              ) -> tuple[ModeParameters, dict[str, float]]:
    """The pass driver fitted on the passing frames, the yield driver on the yielding ones (module docstring).

    Frames count if their future is observed up to ``horizon_s``; ``maxiter``: Powell's sweeps.  Returns
    the parameters and the fit's losses (``loss_pass``, ``loss_yield``) and frame counts.
    """
    start = FIT_START if start is None else start
    horizon = int(round(horizon_s / data.dt))
    if horizon < 1 or horizon > data.future.shape[1]:
        raise ValueError(f"fit horizon {horizon_s} s is outside the observed futures' "
                         f"{data.future.shape[1] * data.dt:g} s")
    seen = np.isfinite(data.future[:, :horizon]).all(axis=1)
    rng = np.random.default_rng(seed)
    out, info = start, {}
    for yielding, free, name in ((False, PASS_FREE, "pass"), (True, YIELD_FREE, "yield")):
        rows = np.flatnonzero(seen & (data.label_pass != yielding))
        info[f"frames_{name}"] = float(rows.size)
        if rows.size == 0:
            raise ValueError(f"no {name} frame observed up to {horizon_s} s: nothing to fit the {name} mode on")
        if rows.size > max_frames:
            rows = np.sort(rng.choice(rows, max_frames, replace=False))
        out, info[f"loss_{name}"] = _fit_one(data, rows, free, out, yielding, horizon, maxiter)
    return out, info


def file_folds(groups: np.ndarray, folds: int) -> np.ndarray:
    """(F,) the fold of each frame: the sorted distinct groups (recording files) dealt round-robin into ``folds``."""
    names = sorted(set(np.asarray(groups).tolist()))
    if len(names) < 2:
        raise ValueError(f"cross-validation by file needs at least 2 recording files, got {len(names)}")
    k = min(int(folds), len(names))
    fold_of = {name: i % k for i, name in enumerate(names)}
    return np.array([fold_of[g] for g in np.asarray(groups).tolist()], dtype=np.int64)


FoldTask = tuple[ModeFitData, float, ModeParameters | None, int, int, int]


def _fit_fold(args: FoldTask) -> tuple[ModeParameters, dict[str, float]]:
    data, horizon_s, start, max_frames, seed, maxiter = args
    return fit_modes(data, horizon_s, start, max_frames, seed, maxiter)


def cross_validated_modes(
    data: ModeFitData,
    step_s: float,
    n: int,
    folds: int = 5,
    horizon_s: float = 3.0,
    start: ModeParameters | None = None,
    max_frames: int = MAX_FRAMES,
    executor: Executor | None = None,
    seed: int = 0,
    maxiter: int = 20,
    on_fold: Callable[[int, ModeParameters], None] | None = None,
) -> tuple[FloatArray, FloatArray, list[ModeParameters]]:
    """Out-of-fold (s_pass, s_yield) (F, n) at k * step_s: each fold's from the drivers fitted without its files.

    Folds: :func:`file_folds`; fits run on ``executor`` (one task per fold) when given.  Also returns each
    fold's parameters.
    """
    from cpt_predictor.forecast.driver_model import mode_positions

    fold = file_folds(data.group, folds)
    k = int(fold.max()) + 1
    tasks = [(data.subset(np.flatnonzero(fold != i)), horizon_s, start, max_frames, seed, maxiter) for i in range(k)]
    results = list(executor.map(_fit_fold, tasks)) if executor is not None else [_fit_fold(t) for t in tasks]
    s_pass = np.full((len(data), n), np.nan)
    s_yield = np.full((len(data), n), np.nan)
    fitted = []
    for i, (params, _) in enumerate(results):
        rows = np.flatnonzero(fold == i)
        s_pass[rows], s_yield[rows] = mode_positions(data.s0[rows], data.v0[rows], data.a0[rows], data.t_clear[rows],
                                                     params, step_s, n)
        fitted.append(params)
        if on_fold is not None:
            on_fold(i, params)
    return s_pass, s_yield, fitted
