"""The outcome trajectories of the interactive utility model: what passing, failing to pass and
yielding cost when the conflict zone is shared in time.

The paper's Assumption-2 utilities (:mod:`.trajectories`) stay inside a 3 s horizon and do not depend on
when the interacting vehicle I leaves the conflict zone.  Here each outcome is a trajectory of the target T
that a driver can picture, priced by the IOC utility of its first N steps plus two interaction terms whose
weights are learned from the labelled decisions (:class:`cpt_predictor.model.decision.InteractionParameters`):

``pass``  (I yields)  xi*_T,p: the free-driving optimum (I absent), extended past the horizon at its final
    speed.  It reaches T's bound (stop line, or the conflict point minus the margin) at ``t_T,bound`` and the
    conflict point at ``t_T``.
``yield`` (let I go first)  the optimum under s_k <= bound for every step before I, at constant speed, has
    cleared the zone (``t_I,clear``), free afterwards (the paper's footnote: the yield bound from I's
    trajectory).  Its wait, ``wait = max(0, t_I,clear - t_T,bound)`` (capped at the lookahead), is priced
    by the waiting weight, so that waiting 0.5 s and waiting 8 s cost differently.
``failed pass`` (T sets off, I does not yield)  T follows the passing optimum for its reaction (commitment)
    time t_r (Green 2000: 0.75-1.5 s), then either brakes at decel_max to a stop (and then still lets I
    go: the same wait as yielding) or carries on; both are priced with the time T spends in the conflict
    zone (T inside (bound, clearance)) within a learned headway of I's zone time (I inside (-margin,
    clearance)), and the better of the two is the outcome (Assumption 2: the best achievable utility).

This module computes what does not depend on the learned weights: the three trajectories' IOC utilities
and the times each vehicle enters and leaves the zone; the wait and the shared zone time, which depend on
the learned headways, are computed from them by :func:`cpt_predictor.model.decision.interactive_outcome_utilities`.
All times are seconds from now on a grid of the model's dt up to ``lookahead_s``; a crossing that does not
happen within the lookahead is reported as the lookahead.  Crossing times are interpolated linearly between
grid steps, so every reported time is continuous in the inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.model.decision import ZoneTimes
from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility.features import HISTORY
from cpt_predictor.utility.solver import objective
from cpt_predictor.utility.trajectories import (
    CLEARANCE_M,
    CONFLICT_MARGIN_M,
    ProblemSolutions,
    WarmStart,
    braking_positions,
    pair_utilities,
)

FloatArray = NDArray[np.float64]

#: Below this speed (m/s) the interacting vehicle is taken as standing: it does not reach the zone.
V_STANDING_MPS = 0.1


@dataclass(frozen=True)
class PairOutcomes:
    """The interactive model's outcome components of B pair-frames (utilities in utility units, times in s)."""

    u_pass: FloatArray  # u(xi*_T,p): the free-driving optimum, no interaction term
    u_yield_path: FloatArray  # u of the let-I-go-first optimum (without the waiting term)
    u_brake_path: FloatArray  # u of commit-for-t_r-then-brake (without the interaction terms)
    t_target: FloatArray  # T's arrival at the conflict point along its passing optimum
    t_interacting: FloatArray  # I's arrival at the conflict point at constant speed
    #: when T enters (crosses its bound) and leaves (clearance) the zone: along the passing optimum, and
    #: committing then braking (a T that stops inside stays until the lookahead)
    t_target_in: FloatArray
    t_target_out: FloatArray
    t_brake_in: FloatArray
    t_brake_out: FloatArray
    #: when I, at constant speed, enters (-margin) and leaves (clearance) the zone
    t_interacting_in: FloatArray
    t_interacting_out: FloatArray
    converged: NDArray[np.bool_]
    #: when T enters the conflict area proper (-margin, as I) along the passing and the commit-then-brake
    #: trajectories (the interactive decision's ``target_zone: conflict``)
    t_target_conflict_in: FloatArray
    t_brake_conflict_in: FloatArray
    lookahead_s: float  # the cap of every time above (s): the model's lookahead rounded to its dt
    bound_s: FloatArray  # T's bound: its stop line, or the conflict point minus the margin without one
    #: (B, N) T's positions s_1..s_N (the model's horizon and dt) of the two decisions' trajectories: the
    #: free-driving optimum (pass) and the let-I-go-first optimum (yield); computed anyway, kept here
    pass_trajectory: FloatArray | None = None
    yield_trajectory: FloatArray | None = None
    #: the three optimisations' solutions (:class:`~.trajectories.ProblemSolutions`: the next frame's warm start)
    solutions: ProblemSolutions | None = None

    def zone_times(self) -> ZoneTimes:
        """The zone entry and exit times, as the interactive decision takes them."""
        return ZoneTimes(target_in=self.t_target_in, target_out=self.t_target_out, brake_in=self.t_brake_in,
                         brake_out=self.t_brake_out, interacting_in=self.t_interacting_in,
                         interacting_out=self.t_interacting_out, lookahead_s=self.lookahead_s,
                         target_conflict_in=self.t_target_conflict_in, brake_conflict_in=self.t_brake_conflict_in)


def crossing_times(s0: FloatArray, x: FloatArray, level: ArrayLike, dt: float) -> FloatArray:
    """(B,) the first time the trajectory s0, x_1..x_M reaches ``level`` (0 if s0 already has; M dt if never).

    Linear interpolation between grid steps.
    """
    level = np.broadcast_to(np.asarray(level, dtype=float), s0.shape)
    path = np.concatenate([s0[:, None], x], axis=1)
    above = path >= level[:, None]
    m = x.shape[1]
    k = np.where(above.any(axis=1), np.argmax(above, axis=1), m + 1)
    out = np.full(s0.shape, m * dt)
    hit = (k >= 1) & (k <= m)
    rows = np.flatnonzero(hit)
    a, b = path[rows, k[rows] - 1], path[rows, k[rows]]
    frac = np.clip((level[rows] - a) / np.where(b > a, b - a, 1.0), 0.0, 1.0)
    out[rows] = (k[rows] - 1 + frac) * dt
    out[k == 0] = 0.0
    return out


def constant_speed_times(s: FloatArray, v: FloatArray, level: float, lookahead: float) -> FloatArray:
    """(B,) when a vehicle at ``s`` keeping speed ``v`` reaches ``level``: 0 if past it, capped at ``lookahead``."""
    ahead = level - s
    moving = v >= V_STANDING_MPS
    t = np.where(moving, ahead / np.where(moving, v, 1.0), np.inf)
    return np.minimum(np.where(ahead <= 0.0, 0.0, t), lookahead)


def extended_pass(x_pass: FloatArray, s0: FloatArray, m: int, dt: float) -> FloatArray:
    """(B, m) the passing optimum's N positions, then its final speed (>= 0) kept up to step m."""
    n = x_pass.shape[1]
    if m <= n:
        return x_pass[:, :m]
    prev = x_pass[:, -2] if n >= 2 else s0
    v_end = np.maximum((x_pass[:, -1] - prev) / dt, 0.0)
    tail = x_pass[:, -1:] + v_end[:, None] * dt * np.arange(1, m - n + 1)[None, :]
    return np.concatenate([x_pass, tail], axis=1)


def commit_then_brake(x_ext: FloatArray, hist: FloatArray, k_r: int, dt: float, decel: float) -> FloatArray:
    """(B, m) the extended passing trajectory for ``k_r`` steps, then braking at ``decel`` to a stop, standing.

    ``hist`` (B, >= 2): the observed positions ending now; the braking starts from the speed at step ``k_r``
    (for k_r = 0 the present speed, from the last two observed positions).
    """
    m = x_ext.shape[1]
    if k_r >= m:
        return x_ext.copy()
    path = np.concatenate([hist[:, -2:], x_ext], axis=1)  # s_-1, s_0, s_1 .. s_m
    s_r = path[:, k_r + 1]
    v_r = np.maximum((s_r - path[:, k_r]) / dt, 0.0)
    brake = braking_positions(s_r, v_r, m - k_r, dt, decel)
    return np.concatenate([x_ext[:, :k_r], brake], axis=1)


def pair_outcomes(
    s_hist_T: ArrayLike,
    s_I: ArrayLike,
    v_I: ArrayLike,
    stop_line_s: ArrayLike,
    model: UtilityModel,
    *,
    margin: float = CONFLICT_MARGIN_M,
    clearance: float = CLEARANCE_M,
    warm: WarmStart | None = None,
) -> PairOutcomes:
    """The outcome components of B pair-frames (see the module docstring); inputs (and ``warm``) as
    :func:`.pair_utilities`."""
    hist = np.atleast_2d(np.asarray(s_hist_T, dtype=float))[:, -HISTORY:]
    s_I = np.asarray(s_I, dtype=float).reshape(-1)
    v_I = np.asarray(v_I, dtype=float).reshape(-1)
    line = np.asarray(stop_line_s, dtype=float).reshape(-1)
    B, n, dt = hist.shape[0], int(model.horizon), float(model.dt)
    look = float(model.lookahead_s)
    m = max(n, int(round(look / dt)))
    look = m * dt
    bound = np.where(np.isnan(line), -float(margin), line)
    t_I_in = constant_speed_times(s_I, v_I, -float(margin), look)
    t_I = constant_speed_times(s_I, v_I, 0.0, look)
    t_I_out = constant_speed_times(s_I, v_I, float(clearance), look)
    u = pair_utilities(hist, s_I, v_I, line, model, return_trajectories=True, margin=margin,
                       clearance=clearance, yield_until_s=np.minimum(t_I_out, look), noyield=False, warm=warm)
    s0 = hist[:, -1]
    assert u.pass_trajectory is not None and u.interacting_trajectory is not None
    x_ext = extended_pass(u.pass_trajectory, s0, m, dt)
    k_r = int(round(float(model.reaction_time_s) / dt))
    x_brake = commit_then_brake(x_ext, hist, k_r, dt, float(model.decel_max))
    # the five crossings in one call (row by row the same numbers as one call each)
    far = np.full(B, float(clearance))
    times = crossing_times(np.tile(s0, 5), np.concatenate([x_ext, x_ext, x_ext, x_brake, x_brake]),
                           np.concatenate([bound, np.zeros(B), far, bound, far]), dt)
    t_T_bound, t_T, t_T_out, tb_in, tb_out = times.reshape(5, B)
    theta = np.where(np.asarray(model.features) == "proximity", 0.0, np.asarray(model.theta, dtype=float))
    u_brake = objective(model, hist, np.tile(theta, (B, 1)), u.interacting_trajectory, x_brake[:, :n])
    return PairOutcomes(
        u_pass=u.u_pass_yield,
        u_yield_path=u.u_yield,
        u_brake_path=np.asarray(u_brake, dtype=float),
        t_target=t_T,
        t_interacting=t_I,
        t_target_in=t_T_bound,
        t_target_out=t_T_out,
        t_brake_in=tb_in,
        t_brake_out=tb_out,
        t_interacting_in=t_I_in,
        t_interacting_out=t_I_out,
        converged=u.converged,
        t_target_conflict_in=crossing_times(s0, x_ext, -float(margin), dt),
        t_brake_conflict_in=crossing_times(s0, x_brake, -float(margin), dt),
        lookahead_s=look,
        bound_s=np.asarray(bound, dtype=float),
        pass_trajectory=u.pass_trajectory,
        yield_trajectory=u.yield_trajectory,
        solutions=u.solutions,
    )
