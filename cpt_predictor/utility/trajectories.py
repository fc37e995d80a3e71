"""The three best-achievable utilities of Assumption 2 for a target / interacting pair (paper section III-B).

For a pair-frame (target T, interacting vehicle I, both in Frenet s relative to the conflict point,
s < 0 before it) and the linear utility u = theta^T sum_k phi_k (eq. ``linear_cost``) over the
horizon N, :func:`pair_utilities` computes, for a whole batch of pairs at once:

``u_pass_yield``  u(xi_I,y, xi*_T,p): T passes and I yields.  The paper: "the best achievable utility
    as if the interacting vehicle was not there".  So I is absent: the optimum of the speed,
    acceleration and jerk terms with **no proximity term** (theta_proximity is not used).
``u_pass_noyield``  u(xi_I,ny, [xi*_T,p(1:k0); xi_T,brake(k0:N)]): T sets off to pass, I keeps its
    initial speed (s_I,k = s_I + v_I k dt).  The trajectory is the first k0 steps of the optimal
    passing trajectory above, then braking at ``decel_max`` (backward-difference acceleration exactly
    -decel_max until the speed reaches 0, then standing).  k0 is the largest k0 in 0..N whose
    trajectory is collision-free, where a collision is a step at which both vehicles occupy the
    conflict zone: T when ``bound < s_T < clearance`` (``bound`` is T's stop line, see below), I when
    ``-margin < s_I < clearance``.  So T passes first if it clears the zone before I reaches it, or
    brakes in time to stay behind its line; if no k0 avoids the collision (T is already too close),
    k0 = 0 (brake now).  The utility includes the proximity term to the constant-speed I.
``u_yield``  u(xi_I,ny, xi*_T,y): the optimum under the yield constraint s_k <= bound for all k
    (Fig. 6 b), with the proximity term to the constant-speed I in the objective.  ``bound`` is the
    stop line if the map gives one, else the conflict point minus ``margin``.  If T cannot stop
    behind the bound even braking at 90 % of ``decel_max`` (it is too fast or already past it), the
    bound moves to where that braking stops it plus 0.1 m (reported as ``yield_bound``).

Physical bounds on every optimised trajectory: -decel_max <= acc_k <= accel_max (default
accel_max = decel_max).  Without them the optimum is degenerate: the Gaussian features are
bounded, so an instantaneous change of speed costs only about theta_acc + 2 theta_jerk, and the
"optimal" yield would be to drive into the line at full speed and stop in one step.

The objective is not concave (bounded Gaussian features: with tight scales its local maxima can
differ by whole utility units), so "optimum" means the best local maximum the interior-point
solver (:mod:`.solver`) reaches from physically meaningful starts: for passing, both the
constant-speed extrapolation and the linear-quadratic tracking trajectory (the better result is
kept; if the yield optimum, a feasible passing trajectory, scores higher without its proximity
term, passing is re-solved from it, so u_pass_yield >= u_yield whenever theta_proximity <= 0);
for yielding, the constant-speed extrapolation if it stays behind the bound, else a smooth stop
behind it.  Deterministic, and a pair's numbers do not depend on the other pairs of the batch.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility.features import HISTORY
from cpt_predictor.utility.solver import (
    MU_COLD,
    MU_WARM,
    NO_BOUND,
    objective,
    quadratic_start,
    shifted_start,
    solve_batch,
)

FloatArray = NDArray[np.float64]

#: Without a stop line, T's yield bound is this far (m) before the conflict point; I's conflict zone starts here.
CONFLICT_MARGIN_M = 3.0
#: A vehicle has cleared the conflict zone this far (m) past the conflict point.
CLEARANCE_M = 3.0
#: The start trajectory of the yield problem brakes at this fraction of decel_max at most.
_INIT_BRAKE_FRACTION = 0.9
#: The start trajectory of the yield problem stops this far (m) behind the bound.
_INIT_GAP_M = 0.1
#: The three optimisations of a pair-frame, in this order (:class:`ProblemSolutions`): the passing problem
#: from the constant-speed start and from the linear-quadratic start, and the yield problem.
PROBLEMS = ("pass_constant", "pass_lq", "yield")
#: A warm start is not taken (the pair's inputs jumped) where T's present position or speed is this far
#: from where the previous frame's solution put it now (m, m/s).
INPUT_JUMP_M = 1.0
INPUT_JUMP_MPS = 2.0
#: The two passing problems' previous solutions this close (m, every step) were one optimum: solved once.
SAME_OPTIMUM_M = 1e-6
#: A warm start at most this many model steps after its solution (a later one is cold).
MAX_WARM_STEPS = 3


@dataclass(frozen=True)
class ProblemSolutions:
    """The solutions of the three optimisations (:data:`PROBLEMS`) of B pair-frames: the warm start of the next.

    ``s_hist`` (B, 3) T's history the problems started from; ``x`` (B, 3, N) their optimal positions;
    ``multipliers`` (B, 3, 3, N) their final multipliers (:attr:`.solver.SolveResult.multipliers`);
    ``warm`` (B, 3) solved from a warm start; ``iterations`` (B, 3) Newton iterations.  A row of NaN
    ``x``: no solution (a pair whose utilities failed).
    """

    s_hist: FloatArray
    x: FloatArray
    multipliers: FloatArray
    warm: NDArray[np.bool_]
    iterations: NDArray[np.int64]

    def __len__(self) -> int:
        """Number of pair-frames."""
        return int(self.s_hist.shape[0])

    def subset(self, index: np.ndarray | slice) -> ProblemSolutions:
        """The pair-frames selected by ``index``."""
        return ProblemSolutions(self.s_hist[index], self.x[index], self.multipliers[index], self.warm[index],
                                self.iterations[index])

    @staticmethod
    def concat(parts: list[ProblemSolutions]) -> ProblemSolutions:
        """The pair-frames of several, in order (at least one)."""
        return ProblemSolutions(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                                  ("s_hist", "x", "multipliers", "warm", "iterations")))

    @staticmethod
    def missing(batch: int, n: int) -> ProblemSolutions:
        """``batch`` rows without a solution (NaN)."""
        nan = np.full((batch, len(PROBLEMS), n), np.nan)
        return ProblemSolutions(np.full((batch, HISTORY), np.nan), nan, np.full((batch, len(PROBLEMS), 3, n), np.nan),
                                np.zeros((batch, len(PROBLEMS)), dtype=bool),
                                np.zeros((batch, len(PROBLEMS)), dtype=np.int64))


@dataclass(frozen=True)
class WarmStart:
    """Where B pair-frames may start from: their previous frame's :class:`ProblemSolutions` and how many model
    steps ago it was (``steps`` (B,); -1, or a row of NaN solutions: cold)."""

    previous: ProblemSolutions
    steps: NDArray[np.int64]

    def subset(self, index: np.ndarray | slice) -> WarmStart:
        """The pair-frames selected by ``index``."""
        return WarmStart(self.previous.subset(index), np.asarray(self.steps)[index])

    @staticmethod
    def cold(batch: int, n: int) -> WarmStart:
        """No warm start for any of ``batch`` rows."""
        return WarmStart(ProblemSolutions.missing(batch, n), np.full(batch, -1, dtype=np.int64))


@dataclass(frozen=True)
class PairUtilities:
    """The Assumption-2 utilities of a batch of B pair-frames (and, on request, their trajectories)."""

    u_pass_yield: FloatArray  # (B,)
    u_pass_noyield: FloatArray  # (B,)
    u_yield: FloatArray  # (B,)
    k0: NDArray[np.int_]  # (B,) steps of the passing trajectory kept before braking (N: no braking)
    yield_bound: FloatArray  # (B,) the bound the yield trajectory respects (m)
    converged: NDArray[np.bool_]  # (B,) both optimisations met the KKT tolerance
    #: (B, N) future positions s_1..s_N, or None unless ``return_trajectories``
    pass_trajectory: FloatArray | None = None
    noyield_trajectory: FloatArray | None = None
    yield_trajectory: FloatArray | None = None
    interacting_trajectory: FloatArray | None = None
    #: the three optimisations' solutions (the next frame's warm start)
    solutions: ProblemSolutions | None = None


def _column(name: str, values: ArrayLike, batch: int, allow_nan: bool = False) -> FloatArray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size == 1 and batch > 1:
        arr = np.full(batch, arr[0])
    if arr.shape != (batch,):
        raise ValueError(f"{name} has shape {np.shape(values)}, expected ({batch},) (one value per pair)")
    bad = ~np.isfinite(arr) & ~(allow_nan & np.isnan(arr))
    if bad.any():
        i = int(np.nonzero(bad)[0][0])
        raise ValueError(f"{name}[{i}] = {float(arr[i])!r} is not finite")
    return arr


def constant_speed_positions(s0: ArrayLike, v0: ArrayLike, n: int, dt: float) -> FloatArray:
    """(B, n) positions at steps 1..n of vehicles keeping speed ``v0`` from ``s0``."""
    k = np.arange(1, n + 1) * dt
    return np.asarray(s0, dtype=float)[:, None] + np.asarray(v0, dtype=float)[:, None] * k


def braking_positions(s0: ArrayLike, v0: ArrayLike, n: int, dt: float, decel: ArrayLike) -> FloatArray:
    """(B, n) positions at steps 1..n braking from speed ``v0`` at ``decel`` (> 0, per pair or one) to a stop.

    The backward-difference acceleration is -decel until the last, partial step, then the vehicle
    stands; a negative ``v0`` (reversing) brakes towards 0 the same way.
    """
    v0 = np.asarray(v0, dtype=float)[:, None]
    decel = np.asarray(decel, dtype=float).reshape(-1, 1)
    j = np.arange(1, n + 1)
    speed = np.sign(v0) * np.maximum(np.abs(v0) - j * decel * dt, 0.0)
    return np.asarray(s0, dtype=float)[:, None] + dt * np.cumsum(speed, axis=1)


def _yield_start(
    s0: FloatArray, v0: FloatArray, bound: FloatArray, n: int, dt: float, decel_max: float
) -> tuple[FloatArray, FloatArray]:
    """The effective yield bound and a strictly feasible start trajectory for the yield problem."""
    brake = _INIT_BRAKE_FRACTION * decel_max
    vpos = np.maximum(v0, 0.0)
    eff = np.maximum(bound, s0 + vpos**2 / (2.0 * brake) + _INIT_GAP_M)
    x_const = constant_speed_positions(s0, v0, n, dt)
    room = eff - _INIT_GAP_M - s0  # > 0 where v0 > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        decel = np.where(vpos > 0.0, vpos**2 / (2.0 * np.maximum(room, 1e-12)), brake)
    x_brake = braking_positions(s0, v0, n, dt, decel)
    coasting_fits = x_const.max(axis=1) <= eff - _INIT_GAP_M
    return eff, np.where(coasting_fits[:, None], x_const, x_brake)


@functools.lru_cache(maxsize=16)
def _switch_steps(n: int) -> tuple[NDArray[np.int_], NDArray[np.bool_]]:
    """(n+1, n) steps after the switch to braking for each candidate k0 = 0..n (clipped at 0), and passing masks."""
    j = np.arange(1, n + 1)[None, :] - np.arange(n + 1)[:, None]
    return np.maximum(j, 0), j <= 0


def _noyield_trajectory(
    s_hist: FloatArray,
    x_pass: FloatArray,
    s_I_traj: FloatArray,
    bound: FloatArray,
    model: UtilityModel,
    margin: float,
    clearance: float,
) -> tuple[FloatArray, NDArray[np.int_]]:
    """The passing-then-braking trajectory with the largest collision-free k0, and k0 (see the module doc).

    All n + 1 candidates at once: braking after k0 from speed v = v_k0 gives
    s_{k0+j} = s_k0 + dt sign(v) sum_{i=1..j} max(|v| - i a dt, 0), in closed form.
    """
    B, n = x_pass.shape
    dt, a_dt = model.dt, model.decel_max * model.dt
    jj, passing = _switch_steps(n)
    s = np.concatenate([s_hist[:, -2:], x_pass], axis=1)  # s_{-1}, s_0, s_1..s_N
    v_k0 = (s[:, 1:] - s[:, :-1]) * (1.0 / dt)  # (B, n+1): v_0 .. v_N
    absv = np.abs(v_k0)[:, :, None]
    m = np.minimum(jj, np.floor(absv * (1.0 / a_dt)))  # braking steps with positive speed
    cand = s[:, 1:, None] + (dt * np.sign(v_k0))[:, :, None] * (m * absv - (0.5 * a_dt) * m * (m + 1.0))
    cand = np.where(passing, x_pass[:, None, :], cand)  # (B, n+1, n)
    i_in = (s_I_traj > -margin) & (s_I_traj < clearance)
    collide = ((cand > bound[:, None, None]) & (cand < clearance) & i_in[:, None, :]).any(axis=2)  # (B, n+1)
    free = ~collide
    best = np.where(free.any(axis=1), n - np.argmax(free[:, ::-1], axis=1), 0)
    return cand[np.arange(B), best], best


def _warm_rows(warm: WarmStart, hist: FloatArray, dt: float) -> NDArray[np.bool_]:
    """(B,) the rows that start warm: a previous solution at most :data:`MAX_WARM_STEPS` steps old, and T's
    present position and speed within :data:`INPUT_JUMP_M` / :data:`INPUT_JUMP_MPS` of what it planned for now."""
    prev, steps = warm.previous, np.asarray(warm.steps, dtype=np.int64)
    B = hist.shape[0]
    if len(prev) != B or steps.shape != (B,):
        raise ValueError(f"warm start for {len(prev)} pair-frames ({steps.shape} steps), expected {B}")
    ok = (steps >= 0) & (steps <= MAX_WARM_STEPS) & np.isfinite(prev.x).all(axis=(1, 2)) & np.isfinite(
        prev.multipliers).all(axis=(1, 2, 3)) & np.isfinite(prev.s_hist).all(axis=1)
    if not ok.any():
        return ok
    # the previous frame's plan (its constant-speed passing problem) at now
    path = np.concatenate([prev.s_hist[:, -2:], np.where(ok[:, None], prev.x[:, 0], 0.0)], axis=1)
    k = np.clip(steps, 0, MAX_WARM_STEPS) + 1
    rows = np.arange(B)
    s_plan, v_plan = path[rows, k], (path[rows, k] - path[rows, k - 1]) / dt
    v_now = (hist[:, -1] - hist[:, -2]) / dt
    return ok & (np.abs(hist[:, -1] - s_plan) <= INPUT_JUMP_M) & (np.abs(v_now - v_plan) <= INPUT_JUMP_MPS)


def pair_utilities(
    s_hist_T: ArrayLike,
    s_I: ArrayLike,
    v_I: ArrayLike,
    stop_line_s: ArrayLike,
    model: UtilityModel,
    *,
    return_trajectories: bool = False,
    accel_max: float | None = None,
    margin: float = CONFLICT_MARGIN_M,
    clearance: float = CLEARANCE_M,
    yield_until_s: ArrayLike | None = None,
    noyield: bool = True,
    warm: WarmStart | None = None,
) -> PairUtilities:
    """The three Assumption-2 utilities of B pair-frames (see the module docstring for the definitions).

    ``s_hist_T`` (B, K >= 3): the target's positions at ``model.dt`` spacing ending now (only the last
    three are used); ``s_I``, ``v_I`` (B,): the interacting vehicle's position and speed now;
    ``stop_line_s`` (B,): the target's stop line (nan: the conflict point minus ``margin``).
    ``yield_until_s`` (B,): how long (s) the yield trajectory must stay behind its bound (the time the
    interacting vehicle needs to clear the conflict zone; the interactive model's "let I go first"),
    free afterwards; ``None``: the whole horizon (the paper's Fig. 6 b).  ``noyield`` False skips the paper's
    passing-then-braking trajectory (``u_pass_noyield`` NaN, ``k0`` -1): the interactive model builds its own.
    ``warm``: each pair-frame's previous solutions (:class:`WarmStart`); its three problems start from them,
    shifted (see :func:`_warm_rows` for when they do not).  The result is the local maximum reached from
    that start, the same as the cold start's to the solver's accuracy wherever the objective has one
    maximum near the start (docs/performance.md, "Warm starts"); ``solutions`` (always returned) are the
    next frame's warm start.
    """
    hist = np.asarray(s_hist_T, dtype=float)
    if hist.ndim == 1:
        hist = hist[None, :]
    if hist.ndim != 2 or hist.shape[1] < HISTORY:
        raise ValueError(f"s_hist_T has shape {np.shape(s_hist_T)}, expected (B, K) with K >= {HISTORY}")
    hist = hist[:, -HISTORY:]
    if not np.isfinite(hist).all():
        i = int(np.nonzero(~np.isfinite(hist).all(axis=1))[0][0])
        raise ValueError(f"s_hist_T[{i}] = {hist[i].tolist()} has a non-finite position")
    B, n, dt = hist.shape[0], int(model.horizon), float(model.dt)
    s_I = _column("s_I", s_I, B)
    v_I = _column("v_I", v_I, B)
    line = _column("stop_line_s", stop_line_s, B, allow_nan=True)
    bound = np.where(np.isnan(line), -float(margin), line)
    decel = float(model.decel_max)
    accel = decel if accel_max is None else float(accel_max)
    if not accel > 0.0:
        raise ValueError(f"accel_max = {accel_max!r} must be > 0")
    if not (np.isfinite(margin) and np.isfinite(clearance) and margin >= 0.0 and clearance >= 0.0):
        raise ValueError(f"margin = {margin!r} and clearance = {clearance!r} must be finite and >= 0")
    if B == 0:
        empty = np.zeros(0)
        return PairUtilities(empty, empty, empty, np.zeros(0, dtype=int), empty, np.zeros(0, dtype=bool),
                             solutions=ProblemSolutions.missing(0, n))

    s0, v0 = hist[:, -1], (hist[:, -1] - hist[:, -2]) / dt
    s_I_traj = constant_speed_positions(s_I, v_I, n, dt)
    theta = np.asarray(model.theta, dtype=float)
    theta_pass = np.where(np.asarray(model.features) == "proximity", 0.0, theta)
    yield_bound, x_yield0 = _yield_start(s0, v0, bound, n, dt, decel)
    yield_bounds = np.repeat(yield_bound[:, None], n, axis=1)
    if yield_until_s is not None:
        until = _column("yield_until_s", yield_until_s, B)
        held = np.arange(1, n + 1)[None, :] * dt < until[:, None]
        yield_bounds = np.where(held, yield_bounds, NO_BOUND)

    # Two starts for the passing problem (the objective is not concave and its local maxima differ by
    # whole utility units): the constant-speed extrapolation and the linear-quadratic tracking
    # trajectory; the better result is kept.  One batch: [pass from constant speed, pass from LQ, yield].
    x_const = constant_speed_positions(s0, v0, n, dt)
    x_lq, lq_ok = quadratic_start(model, hist, theta_pass, s_I_traj, n, decel, accel)
    x_lq = np.where(lq_ok[:, None], x_lq, x_const)
    cold = np.concatenate([x_const, x_lq, x_yield0])
    starts, lam0, mu0 = cold, None, np.full(3 * B, MU_COLD)
    use = _warm_rows(warm, hist, dt) if warm is not None else np.zeros(B, dtype=bool)
    if use.any():
        # Warm: each problem from its own solution of the previous frame, shifted (solver.shifted_start);
        # where it is not strictly feasible, or does not converge, from its cold start as above.
        prev, rows = warm.previous, np.flatnonzero(use)
        at = np.concatenate([rows, B + rows, 2 * B + rows])  # the warm problems, problem by problem
        starts, cold, lam0 = cold.copy(), cold.copy(), np.full((3 * B, 3, n), np.nan)
        starts[at], lam0[at] = shifted_start(np.tile(hist[rows], (3, 1)), np.tile(prev.s_hist[rows], (3, 1)),
                                             prev.x[rows].transpose(1, 0, 2).reshape(-1, n),
                                             prev.multipliers[rows].transpose(1, 0, 2, 3).reshape(-1, 3, n),
                                             np.tile(warm.steps[rows], 3), dt)
        mu0[at] = MU_WARM
        # the two passing problems whose previous solutions were one optimum stay one problem (solve_batch
        # solves identical problems once): the first's start, multipliers and cold start for both
        same = rows[np.abs(prev.x[rows, 0] - prev.x[rows, 1]).max(axis=1) <= SAME_OPTIMUM_M]
        starts[B + same], lam0[B + same], cold[B + same] = starts[same], lam0[same], cold[same]
    res = solve_batch(
        model,
        np.concatenate([hist, hist, hist]),
        np.concatenate([np.tile(theta_pass, (2 * B, 1)), np.tile(theta, (B, 1))]),
        np.concatenate([s_I_traj, s_I_traj, s_I_traj]),
        np.concatenate([np.full((2 * B, n), NO_BOUND), yield_bounds]),
        starts,
        decel,
        accel,
        mu_init=mu0,
        lam_init=lam0,
        cold_x0=None if lam0 is None else cold,
    )
    u_a, u_b = res.utility[:B], res.utility[B : 2 * B]
    second = u_b > u_a
    x_pass = np.where(second[:, None], res.x[B : 2 * B], res.x[:B])
    u_pass = np.where(second, u_b, u_a)
    x_yield, u_yield = res.x[2 * B :], res.utility[2 * B :]
    converged = np.where(second, res.converged[B : 2 * B], res.converged[:B]) & res.converged[2 * B :]
    # The objective is not concave: where the yield optimum (a feasible passing trajectory) scores higher
    # without its proximity term than the passing optimum found, the latter is a poorer local maximum.
    # Restart the passing problem from the yield optimum there, so u_pass_yield is the best of both.
    theta_pass_b = np.tile(theta_pass, (B, 1))
    u_free_yield = objective(model, hist, theta_pass_b, s_I_traj, x_yield)
    poor = u_free_yield > u_pass + 1e-9 * (1.0 + np.abs(u_pass))
    if poor.any():
        again = solve_batch(
            model,
            hist[poor],
            theta_pass_b[poor],
            s_I_traj[poor],
            np.full(int(poor.sum()), NO_BOUND),
            x_yield[poor],
            decel,
            accel,
        )
        x_pass[poor], u_pass[poor] = again.x, again.utility
        converged[poor] &= again.converged
    if noyield:
        x_noyield, k0 = _noyield_trajectory(hist, x_pass, s_I_traj, bound, model, float(margin), float(clearance))
        u_noyield = objective(model, hist, np.tile(theta, (B, 1)), s_I_traj, x_noyield)
    else:
        x_noyield, k0, u_noyield = np.full_like(x_pass, np.nan), np.full(B, -1), np.full(B, np.nan)
    assert res.iteration_counts is not None and res.warm is not None
    solutions = ProblemSolutions(
        s_hist=hist,
        x=res.x.reshape(3, B, n).transpose(1, 0, 2),
        multipliers=res.multipliers.reshape(3, B, 3, n).transpose(1, 0, 2, 3),
        warm=res.warm.reshape(3, B).T,
        iterations=res.iteration_counts.reshape(3, B).T,
    )
    out = PairUtilities(
        u_pass_yield=u_pass,
        u_pass_noyield=np.asarray(u_noyield, dtype=float),
        u_yield=u_yield,
        k0=k0,
        yield_bound=yield_bound,
        converged=converged,
        solutions=solutions,
    )
    if not return_trajectories:
        return out
    return replace(
        out,
        pass_trajectory=x_pass,
        noyield_trajectory=x_noyield,
        yield_trajectory=x_yield,
        interacting_trajectory=s_I_traj,
    )
