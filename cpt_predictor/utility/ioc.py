"""theta by continuous inverse optimal control (paper section III-B-1, eqs. ``optimal_lambda``, ``maximum_entropy``).

The demonstrations are decision-free target trajectories; under the maximum-entropy model a
trajectory xi is exp(u(xi; theta))-likely, u = theta^T sum_k phi_k (eq. ``linear_cost``).  The
partition function is approximated as in Levine & Koltun (2012), "Continuous inverse optimal
control with locally optimal examples": a second-order expansion of u around each
demonstration, with g and H the gradient and Hessian of u with respect to the demonstration's N
future positions, gives

    log P(xi | theta) ~ 1/2 g^T H^-1 g + 1/2 log |-H| - N/2 log(2 pi).

u is linear in theta, so g = G theta and H = sum_m theta_m H_m with G and H_m the exact
derivatives of the feature sums, computed once per demonstration by casadi from
:mod:`.features` (the same code the utilities use), and expressed in jerk coordinates (the
likelihood is invariant to that linear change of trajectory coordinates up to a constant, and
-H is far better conditioned there).  With h = H^-1 g and w_m = G_m - H_m h the exact theta
derivatives are

    d/dtheta_m           = G_m^T h - 1/2 h^T H_m h + 1/2 tr(H^-1 H_m)
    d2/dtheta_a dtheta_b = w_a^T H^-1 w_b - 1/2 tr(H^-1 H_a H^-1 H_b).

The approximation exists only where -H is positive definite at every demonstration (each is a
local maximum).  That set is convex in theta and the log-likelihood is concave on it (log det is
concave and g^T (-H)^-1 g jointly convex in (g, -H), both affine in theta), with log det a barrier
at its edge: so the mean log-likelihood minus a small L2 penalty is maximised by projected damped
Newton with backtracking that stays inside (L-BFGS-B, tried first, stalls at that edge: its line
search cannot handle the -inf outside).  Demonstrations that are not local maxima at the start
(the candidate start at which most are), or that the fit drives to a numerically singular -H (a
flat direction there, e.g. all features saturated), are left out and counted in the message.
The scale of theta is fixed by the likelihood itself (the larger theta, the more a
demonstration's sub-optimality g costs; exactly optimal demonstrations leave only the L2 penalty).

Weights without information stay at the given value (``theta0`` or the model's): the proximity
weight when no demonstration comes with an interacting vehicle.  Default sign bounds: theta >= 0
for speed, acceleration and jerk (rewards), theta <= 0 for proximity (a penalty, docs/model.md, point 2).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility.features import HISTORY, feature_sums, kinematics, trajectory

FloatArray = NDArray[np.float64]

#: Default L2 penalty on theta, per demonstration (the objective is the mean log-likelihood).
DEFAULT_L2 = 1e-6


@dataclass(frozen=True)
class IocResult:
    """The fitted weights and how the fit went."""

    theta: tuple[float, ...]
    log_likelihood: float  # sum over the used demonstrations, at theta (without the penalty)
    n_demos: int  # demonstrations used
    converged: bool
    message: str


@dataclass(frozen=True)
class _Demo:
    G: FloatArray  # (n_d, N, M) gradients of the feature sums (in jerk coordinates, see _jerk_coordinates)
    H: FloatArray  # (n_d, M, N, N) their Hessians (same coordinates)
    has_I: NDArray[np.bool_]  # (n_d,)
    log_det_T: float = 0.0  # log|det T| of the coordinate change (subtracted: the density is of positions)


@functools.lru_cache(maxsize=32)
def _derivative_function(
    features: tuple[str, ...], scales: tuple[float, ...], v_traffic: float, dt: float, n: int, with_I: bool
) -> ca.Function:
    """casadi: (future x, history h, s_I) -> (d sums/dx (M x N), stacked Hessians (M N x N))."""
    model = UtilityModel(features=features, theta=(0.0,) * len(features), scales=scales, v_traffic=v_traffic, dt=dt)
    x = ca.SX.sym("x", n)
    h = ca.SX.sym("h", HISTORY)
    s_I = ca.SX.sym("s_I", n)
    sums = feature_sums(trajectory(h, x), model, s_I if with_I else None)
    jac = ca.jacobian(sums, x)
    hess = ca.vertcat(*[ca.hessian(sums[m], x)[0] for m in range(len(features))])
    return ca.Function("feature_derivatives", [x, h, s_I], [ca.densify(jac), ca.densify(hess)])


def feature_derivatives(
    demo: ArrayLike, model: UtilityModel, s_I: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray]:
    """Exact (casadi) gradient (N, M) and Hessians (M, N, N) of the feature sums w.r.t. the future positions.

    ``demo`` holds 3 history positions then N future ones; ``s_I`` the interacting vehicle's
    positions at the N future steps (or None: no proximity feature).
    """
    s = np.asarray(demo, dtype=float)
    n = s.size - HISTORY
    f = _derivative_function(
        tuple(model.features),
        tuple(map(float, model.scales)),
        float(model.v_traffic),
        float(model.dt),
        n,
        s_I is not None,
    )
    sI = np.zeros(n) if s_I is None else np.asarray(s_I, dtype=float)
    jac, hess = f(s[HISTORY:], s[:HISTORY], sI)
    M = len(model.features)
    return np.asarray(jac).T, np.asarray(hess).reshape(M, n, n)


def _prepare(
    demos: Sequence[ArrayLike], model: UtilityModel, interacting: Sequence[ArrayLike | None] | None
) -> dict[int, _Demo]:
    """Demonstrations grouped by horizon length, with their feature derivatives."""
    if interacting is not None and len(interacting) != len(demos):
        raise ValueError(f"interacting has {len(interacting)} entries for {len(demos)} demonstrations")
    groups: dict[int, list[tuple[FloatArray, FloatArray, bool]]] = {}
    for i, demo in enumerate(demos):
        s = np.asarray(demo, dtype=float)
        if s.ndim != 1 or s.size < HISTORY + 2:
            raise ValueError(
                f"demonstration {i} has shape {s.shape}: expected {HISTORY} history positions and >= 2 future ones"
            )
        if not np.isfinite(s).all():
            raise ValueError(f"demonstration {i} has a non-finite position")
        n = s.size - HISTORY
        sI = None if interacting is None else interacting[i]
        if sI is not None:
            sI = np.asarray(sI, dtype=float).reshape(-1)
            if sI.size == s.size:
                sI = sI[HISTORY:]
            if sI.size != n or not np.isfinite(sI).all():
                raise ValueError(
                    f"interacting trajectory {i} must hold {n} (or {s.size}) finite positions, got {sI.size}"
                )
        G, H = feature_derivatives(s, model, sI)
        groups.setdefault(n, []).append((G, H, sI is not None))
    out = {}
    for n, items in groups.items():
        T = _jerk_coordinates(n, float(model.dt))
        G = np.stack([g for g, _, _ in items])
        H = np.stack([h for _, h, _ in items])
        out[n] = _Demo(
            G=T.T @ G,
            H=T.T @ H @ T,
            has_I=np.array([w for _, _, w in items]),
            log_det_T=float(np.linalg.slogdet(T)[1]),
        )
    return out


@functools.lru_cache(maxsize=32)
def _jerk_coordinates(n: int, dt: float) -> FloatArray:
    """T (N, N): future positions x = T xi + const for the jerks xi (the inverse of the jerk map).

    The Laplace likelihood is invariant to a linear change of the trajectory coordinates up to the
    constant log|det T| (g -> T^T g, H -> T^T H T), and in jerk coordinates -H is far better
    conditioned than in positions (where its spectrum spans ~8 decades).
    """
    J = kinematics(trajectory(np.zeros((n, HISTORY)), np.eye(n)), dt)[2].T
    return np.linalg.inv(J)


def _cholesky(A: FloatArray) -> FloatArray:
    """Batched lower Cholesky factors; a matrix that is not positive definite gives NaN rows (no exception)."""
    try:
        return np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        L = np.full_like(A, np.nan)
        for i, a in enumerate(A):
            try:
                L[i] = np.linalg.cholesky(a)
            except np.linalg.LinAlgError:
                pass
        return L


#: A demonstration counts as a local maximum when the Cholesky pivots of -H (in jerk coordinates) stay above
#: this fraction of the largest: below it -H is numerically singular and its log det and inverse are noise.
_PIVOT_RATIO = 1e-12


#: Demonstrations are kept for a fit only with a margin over _PIVOT_RATIO: one the fit drives towards a
#: singular -H (a flat direction of the utility there: e.g. all its features saturated) is left out.
_KEEP_RATIO = 1e-9


def _in_domain(L: FloatArray, ratio: float = _PIVOT_RATIO) -> NDArray[np.bool_]:
    """(n_d,) whether each Cholesky factor exists and its pivots stay above ``ratio`` of the largest."""
    piv = np.diagonal(L, axis1=1, axis2=2) ** 2
    with np.errstate(invalid="ignore"):
        return ~np.isnan(piv).any(axis=1) & (piv.min(axis=1) >= ratio * piv.max(axis=1))


def _local_maxima(theta: FloatArray, g: _Demo) -> NDArray[np.bool_]:
    """(n_d,) whether -H(theta) is (safely) positive definite at each demonstration: a strict local maximum."""
    return _in_domain(_cholesky(-np.einsum("m,dmij->dij", theta, g.H)), _KEEP_RATIO)


def _log_likelihood(theta: FloatArray, groups: dict[int, _Demo], order: int) -> tuple[float, FloatArray, FloatArray]:
    """The summed Laplace log-likelihood and (``order`` >= 1, 2) its theta-gradient and Hessian.

    -inf if some -H is not positive definite.  With h = H^-1 g and w_m = G_m - H_m h:

        d/dtheta_m       = G_m^T h - 1/2 h^T H_m h + 1/2 tr(H^-1 H_m)
        d2/dtheta_a dtheta_b = w_a^T H^-1 w_b - 1/2 tr(H^-1 H_a H^-1 H_b)   (negative semi-definite)
    """
    M = theta.size
    total, grad, hess = 0.0, np.zeros(M), np.zeros((M, M))
    for n, g in groups.items():
        H = np.einsum("m,dmij->dij", theta, g.H)
        L = _cholesky(-H)
        if not _in_domain(L).all():
            return -math.inf, grad, hess
        gv = g.G @ theta  # (n_d, N)
        try:
            h = np.linalg.solve(H, gv[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:  # positive definite by Cholesky yet numerically singular
            return -math.inf, grad, hess
        logdet = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum()
        total += float(
            0.5 * np.einsum("di,di->", gv, h)
            + 0.5 * logdet
            - (0.5 * n * math.log(2.0 * math.pi) + g.log_det_T) * len(gv)
        )
        if order >= 1:
            Hinv = np.linalg.inv(H)
            K = Hinv[:, None] @ g.H  # (n_d, M, N, N): H^-1 H_m
            Hmh = np.einsum("dmij,dj->dim", g.H, h)  # (n_d, N, M): H_m h
            grad += np.einsum("dim,di->m", g.G, h) - 0.5 * np.einsum("dim,di->m", Hmh, h)
            grad += 0.5 * np.trace(K, axis1=2, axis2=3).sum(axis=0)
            if order >= 2:
                W = g.G - Hmh
                hess += np.einsum("dia,dij,djb->ab", W, Hinv, W, optimize=True)
                hess -= 0.5 * np.einsum("daij,dbji->ab", K, K, optimize=True)
    return total, grad, hess


def _default_bounds(model: UtilityModel) -> list[tuple[float | None, float | None]]:
    return [(None, 0.0) if f == "proximity" else (0.0, None) for f in model.features]


def _start(
    model: UtilityModel, theta0: ArrayLike | None, lo: FloatArray, hi: FloatArray, groups: dict[int, _Demo]
) -> FloatArray:
    """The candidate start at which the most demonstrations are local maxima (model/theta0 first on ties)."""
    M = len(model.features)
    cands = [np.asarray(model.theta if theta0 is None else theta0, dtype=float).reshape(-1)]
    if cands[0].shape != (M,):
        raise ValueError(f"theta0 has {cands[0].size} entries for {M} features")
    neutral = np.array([-0.1 if f == "proximity" else 1.0 for f in model.features])
    cands.append(neutral)
    for m, f in enumerate(model.features):  # one reward at a time, the others small
        if f != "proximity":
            c = 0.01 * neutral
            c[m] = 1.0
            cands.append(c)
    best, best_count = cands[0], -1
    for c in cands:
        c = np.clip(c, lo, hi)
        count = sum(int(_local_maxima(c, g).sum()) for g in groups.values())
        if count > best_count:
            best, best_count = c, count
    return best


def fit_theta(
    demos: Sequence[ArrayLike],
    model: UtilityModel,
    interacting: Sequence[ArrayLike | None] | None = None,
    *,
    l2: float = DEFAULT_L2,
    theta0: ArrayLike | None = None,
    bounds: Sequence[tuple[float | None, float | None]] | None = None,
    max_iter: int = 200,
) -> IocResult:
    """Fit theta to decision-free demonstrations by maximising the Laplace likelihood (see the module doc).

    ``demos``: each 3 history + N future target positions at ``model.dt`` (N may differ between
    demonstrations); ``interacting``: per demonstration the interacting vehicle's positions at the N
    future steps (or the whole K samples), or None.  ``model`` gives the features, scales, v_traffic
    and dt, and the first start candidate (or ``theta0``).  ``bounds``: per feature (lo, hi), None for
    no bound (default: see the module doc).
    """
    if not demos:
        raise ValueError("fit_theta needs at least one demonstration")
    M = len(model.features)
    all_groups = _prepare(demos, model, interacting)
    n_total = sum(len(g.G) for g in all_groups.values())
    bounds = list(_default_bounds(model) if bounds is None else bounds)
    if len(bounds) != M:
        raise ValueError(f"bounds has {len(bounds)} entries for {M} features")
    lo = np.array([-np.inf if b[0] is None else b[0] for b in bounds], dtype=float)
    hi = np.array([np.inf if b[1] is None else b[1] for b in bounds], dtype=float)
    notes: list[str] = []
    free = np.ones(M, dtype=bool)
    if "proximity" in model.features and not any(g.has_I.any() for g in all_groups.values()):
        free[list(model.features).index("proximity")] = False
        notes.append("proximity weight kept at the given value: no demonstration has an interacting vehicle")

    theta = _start(model, theta0, lo, hi, all_groups)
    given = np.clip(np.asarray(model.theta if theta0 is None else theta0, dtype=float).reshape(-1), lo, hi)
    theta[~free] = given[~free]  # a weight the data cannot inform stays at the given value
    converged, message, n_used, groups = False, "", 0, all_groups
    for _ in range(3):  # fit on the demonstrations that are local maxima; re-admit those that become ones
        groups = _subset(all_groups, theta)
        n_used = sum(len(g.G) for g in groups.values())
        if n_used == 0:
            break
        theta, converged, message = _newton(theta, free, lo, hi, groups, n_used, l2, max_iter)
        if sum(len(g.G) for g in _subset(all_groups, theta).values()) == n_used:
            break
    if n_used < n_total:
        notes.append(
            f"{n_total - n_used} of {n_total} demonstrations left out: not a local maximum (-H not negative definite)"
        )
    if n_used == 0:
        return IocResult(tuple(map(float, theta)), -math.inf, 0, False, "; ".join(notes + ["no usable demonstration"]))
    ll = _log_likelihood(theta, groups, 0)[0]
    return IocResult(tuple(float(v) for v in theta), float(ll), n_used, converged, "; ".join([message] + notes))


def _subset(groups: dict[int, _Demo], theta: FloatArray) -> dict[int, _Demo]:
    out = {}
    for n, g in groups.items():
        keep = _local_maxima(theta, g)
        if keep.any():
            out[n] = _Demo(g.G[keep], g.H[keep], g.has_I[keep], g.log_det_T)
    return out


def _newton(
    theta: FloatArray,
    free: NDArray[np.bool_],
    lo: FloatArray,
    hi: FloatArray,
    groups: dict[int, _Demo],
    n_used: int,
    l2: float,
    max_iter: int,
) -> tuple[FloatArray, bool, str]:
    """Maximise mean log-likelihood - l2/2 |theta|^2 over the box by projected damped Newton.

    The objective is concave on the convex set where every -H is positive definite (log det is
    concave, g^T (-H)^-1 g jointly convex in (g, -H), both affine in theta), and log det is a barrier at
    that set's edge: Newton steps with backtracking that stays inside converge to the maximum.
    """

    def value(th: FloatArray) -> float:
        return _log_likelihood(th, groups, 0)[0] / n_used - 0.5 * l2 * float(th @ th)

    theta = theta.copy()
    f = value(theta)
    for it in range(1, max_iter + 1):
        _, g, Hs = _log_likelihood(theta, groups, 2)
        g = g / n_used - l2 * theta
        Hs = Hs / n_used - l2 * np.eye(theta.size)
        # active bounds: at the bound with the gradient pushing outwards
        active = ~free | ((theta <= lo) & (g < 0)) | ((theta >= hi) & (g > 0))
        F = ~active
        if not F.any():
            return theta, True, f"converged in {it} Newton iterations (all weights at bounds)"
        # Newton step; curvature floored (round-off near the barrier can make the Hessian indefinite)
        w, V = np.linalg.eigh(-Hs[np.ix_(F, F)])
        w = np.maximum(np.abs(w), 1e-10 * max(float(np.abs(w).max()), 1e-300))
        step_F = V @ ((V.T @ g[F]) / w)
        decrement = float(g[F] @ step_F)
        if decrement <= 1e-9 * (1.0 + abs(f)):  # half the decrement estimates the remaining gain
            return theta, True, f"converged in {it} Newton iterations"
        step = np.zeros_like(theta)
        step[F] = step_F
        t, moved = 1.0, False
        for _ in range(60):
            cand = np.clip(theta + t * step, lo, hi)
            if np.abs(cand - theta).max() <= 1e-14 * (1.0 + np.abs(theta).max()):
                break
            fc = value(cand)
            if fc >= f + 1e-4 * t * decrement:
                if fc - f <= 1e-15 * abs(f) and decrement <= 1e-6 * (1.0 + abs(f)):  # round-off floor
                    return cand, True, f"converged in {it} Newton iterations (round-off floor)"
                theta, f, moved = cand, fc, True
                break
            t *= 0.5
        if not moved:
            return theta, decrement <= 1e-8 * (1.0 + abs(f)), f"line search stalled after {it} Newton iterations"
    return theta, False, f"no convergence in {max_iter} Newton iterations"
