"""The interior-point solver of the optimal target trajectories of :mod:`.trajectories`, over batches of problems.

Every optimal trajectory of Assumption 2 solves one problem class: over the N future positions
``x = (s_1 .. s_N)``,

    maximize    u(x) = sum_r theta_r exp(-(z_r / c_r)^2),      z = D x + e     (eq. ``linear_cost``)
    subject to  -decel_max <= acc_k <= accel_max,              acc = A x + a0  (k = 1..N)
                x_k <= bound                                                    (k = 1..N)

where the rows ``r`` of ``z`` are the feature arguments of :func:`.features.feature_arguments` at
every step (so ``D``, ``e``, ``A`` and ``a0`` are read off that same code, never re-derived), ``e``
and ``a0`` depend on the history and the interacting vehicle, and ``bound = +inf`` drops the
position constraint.  The problem is small (N = 30) but solved online for many pairs, so instead
of a general NLP solver every problem runs one primal-dual interior-point method (the barrier
method of IPOPT: Fiacco-McCormick barrier updates, fraction-to-the-boundary rule, Armijo
backtracking on the barrier merit function), compiled (:mod:`.interior_point`, numba):

* the Hessian of u is ``D^T diag(h) D`` with ``h`` the second derivatives of the scalar
  Gaussians: banded (3 sub-diagonals), assembled from the sparse rows of ``D`` and ``C`` (read off
  the feature code here, once per problem class) and factorised by a banded Cholesky.  The
  objective is not concave (Gaussians are bounded): negative-curvature Gaussian terms are clipped
  to zero, which keeps the Newton matrix positive definite; they are small next to the jerk and
  acceleration curvature (1/dt^6, 1/dt^4), so convergence stays fast, and optimality is checked on
  the exact KKT conditions;
* z is affine in x, so a trial step costs no matrix product;
* problems are solved one after the other, each independent of the rest of its batch.

The result is a local maximum reached from the given initial trajectories (the caller picks a
physically meaningful one); the tests compare it with IPOPT started from the same point.
"""

from __future__ import annotations

import contextlib
import functools
import threading
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility.features import HISTORY, feature_arguments, kinematics, trajectory
from cpt_predictor.utility.interior_point import (
    MU_MIN,
    OK,
    affine_rows,
    gaussian_utilities,
    solve_problems,
    sparse_product,
)

FloatArray = NDArray[np.float64]
Csr = tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]  # (indptr, indices, data) of a CSR matrix

#: A position bound at or above this (m) is no constraint.
NO_BOUND = 1e6
#: Initial barrier level of a cold start, and of a warm start (:func:`shifted_start`: the previous frame's
#: solution, near this one's optimum, at the final barrier level already).
MU_COLD = 0.1
MU_WARM = MU_MIN

@dataclass(frozen=True)
class SolveResult:
    """Optimal future positions and how the solver got there (one row per problem)."""

    x: FloatArray  # (P, N) future positions s_1..s_N
    utility: FloatArray  # (P,) u(x) (without barrier terms)
    iterations: int  # iterations of the slowest problem
    converged: NDArray[np.bool_]  # (P,) KKT error below tolerance
    kkt_error: FloatArray  # (P,) max of complementarity and Newton decrement at the last check
    multipliers: FloatArray  # (P, 3, N) lambda of acc >= -decel, acc <= accel, x <= bound
    #: (P,) Newton iterations per problem (a failed warm start's too; 0: a copy of an identical problem's)
    iteration_counts: NDArray[np.int64] | None = None
    warm: NDArray[np.bool_] | None = None  # (P,) solved from the warm start given (not from the cold one)


@dataclass(frozen=True, eq=False)  # hashed by identity (cached per problem class)
class _Structure:
    """The linear maps of one (features, scales, v_traffic, N, dt) problem class.

    Feature arguments z = D x + Eh h + EI sI + ec and accelerations acc = A x + Ah h, for future
    positions x, history h and the interacting vehicle's positions sI.
    """

    n: int
    D: FloatArray  # (R, N)
    EhT: FloatArray  # (3, R)
    EIT: FloatArray  # (N, R)
    ec: FloatArray  # (R,)
    AhT: FloatArray  # (3, N)
    inv_scale: FloatArray  # (R,) 1 / scale of each row
    C: FloatArray  # (3N, N): constraint rows [-A; A; I] (C x <= d)
    bandwidth: int  # sub-diagonals of D^T diag(w) D + C^T diag(w_c) C (3: the jerk rows span 4 positions)
    rows: Csr  # the R + N rows of [D; A]
    cols: Csr  # their transpose
    band_map: Csr  # (N (bw + 1), R + N): band_map @ [w, w_a] = lower band storage, flattened band[j, k]
    band_rows: Csr  # band_map's transpose: the band entries each row weight adds to
    accel_rows: Csr  # the N rows of A (accelerations of x at zero history)
    affine: Csr  # (R, N + 3 + N): z = affine @ [x, h, sI] + ec
    offset: Csr  # (R, 3 + N): z at x = 0 is offset @ [h, sI] + ec


@functools.lru_cache(maxsize=16)
def _structure(features: tuple[str, ...], scales: tuple[float, ...], v_traffic: float, n: int, dt: float) -> _Structure:
    model = UtilityModel(features=features, theta=(0.0,) * len(features), scales=scales, v_traffic=v_traffic, dt=dt)

    def affine(hist: FloatArray, future: FloatArray, s_I: FloatArray) -> tuple[FloatArray, FloatArray]:
        traj = trajectory(hist, future)
        z = np.concatenate(feature_arguments(traj, model, s_I), axis=-1)
        return z, kinematics(traj, dt)[1]

    zero = np.zeros((1, n))
    zc, ac = affine(np.zeros((1, HISTORY)), zero, zero)
    zx, ax = affine(np.zeros((n, HISTORY)), np.eye(n), np.zeros((n, n)))
    zh, ah = affine(np.eye(HISTORY), np.zeros((HISTORY, n)), np.zeros((HISTORY, n)))
    zi, _ = affine(np.zeros((n, HISTORY)), np.zeros((n, n)), np.eye(n))
    if np.abs(ac).max() > 0.0:  # pragma: no cover - kinematics are linear
        raise AssertionError("accelerations must be linear in the positions")
    D = (zx - zc).T  # (R, N)
    A = ax.T  # (N, N)
    C = np.concatenate([-A, A, np.eye(n)], axis=0)
    rows = np.concatenate([D, A], axis=0)  # the kernel applies C = [-A; A; I] through A (see interior_point)
    outer = np.einsum("ri,rj->ijr", rows, rows)  # (i, j, row)
    nz = np.nonzero(np.abs(outer).max(axis=2) > 0.0)
    bw = int(np.abs(nz[0] - nz[1]).max())
    band = np.zeros((n, bw + 1, rows.shape[0]))  # band[j, k] = M[j + k, j]
    for k in range(bw + 1):
        band[: n - k, k] = outer[np.arange(k, n), np.arange(n - k)]
    return _Structure(
        n=n,
        D=np.ascontiguousarray(D),
        EhT=np.ascontiguousarray(zh - zc),
        EIT=np.ascontiguousarray(zi - zc),
        ec=zc[0],
        AhT=np.ascontiguousarray(ah),
        inv_scale=np.repeat(1.0 / np.asarray(scales, dtype=float), n),
        C=C,
        bandwidth=bw,
        rows=_csr(rows),
        cols=_csr(rows.T),
        band_map=_csr(band.reshape(n * (bw + 1), -1)),
        band_rows=_csr(band.reshape(n * (bw + 1), -1).T),
        accel_rows=_csr(A),
        affine=_csr(np.concatenate([D, (zh - zc).T, (zi - zc).T], axis=1)),
        offset=_csr(np.concatenate([(zh - zc).T, (zi - zc).T], axis=1)),
    )


def _csr(a: FloatArray) -> Csr:
    """(indptr, indices, data) of the non-zeros of a dense matrix, row by row, columns ascending (as SciPy's CSR)."""
    r, c = np.nonzero(a)
    indptr = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=a.shape[0]))]).astype(np.int64)
    return indptr, c.astype(np.int64), np.asarray(a, dtype=float)[r, c]


@functools.lru_cache(maxsize=64)
def structure_for(model: UtilityModel, n: int, active: tuple[bool, ...] | None = None) -> _Structure:
    """The cached linear maps for ``model`` and horizon ``n`` (``active``: of those features only)."""
    features, scales = tuple(model.features), tuple(float(c) for c in model.scales)
    if active is not None:
        features = tuple(f for f, a in zip(features, active, strict=True) if a)
        scales = tuple(c for c, a in zip(scales, active, strict=True) if a)
    return _structure(features, scales, float(model.v_traffic), n, model.dt)


def _active_features(theta: FloatArray) -> tuple[bool, ...] | None:
    """The features some problem of the batch weights (None: all, or none).

    A feature of weight 0 adds exact zeros to every sum of the kernel: leaving its rows out changes no bit
    of a result, and the kernel runs a quarter faster without the proximity rows the passing problems
    (and the interactive model, whose proximity weight is 0) never weight.
    """
    active = (theta != 0.0).any(axis=0)
    return None if active.all() or not active.any() else tuple(active.tolist())


def objective(model: UtilityModel, s_hist: FloatArray, theta: FloatArray, s_I: FloatArray, x: FloatArray) -> FloatArray:
    """(P,) u = theta^T sum_k phi_k (eq. ``linear_cost``) of future positions ``x`` (P, N), from the cached maps.

    The same value as :func:`.features.utility` (with the proximity term weighted by ``theta``).
    """
    x = np.asarray(x, dtype=float)
    theta = np.asarray(theta, dtype=float)
    active = _active_features(theta)
    if active is not None:
        theta = theta[:, np.asarray(active)]
    return _objective(structure_for(model, x.shape[1], active), s_hist, theta, s_I, x)


def _objective(st: _Structure, s_hist: FloatArray, theta: FloatArray, s_I: FloatArray, x: FloatArray) -> FloatArray:
    """:func:`objective` on a structure (``theta`` of its features)."""
    z = np.empty((x.shape[0], st.D.shape[0]))
    affine_rows(*st.affine, _inputs(x, s_hist, s_I), st.ec, z)
    u = np.empty(x.shape[0])
    gaussian_utilities(z, _theta_rows(theta, st.n), st.inv_scale, u)
    return u


def _inputs(*parts: ArrayLike) -> FloatArray:
    """The rows [x, h, sI] (or [h, sI]) side by side, C-contiguous (the compiled kernels' layout)."""
    return np.ascontiguousarray(np.concatenate([np.asarray(p, dtype=float) for p in parts], axis=1))


def _theta_rows(theta: ArrayLike, n: int) -> FloatArray:
    """(P, R): each problem's weight of every feature row (theta_m repeated over the N steps)."""
    return np.ascontiguousarray(np.repeat(np.asarray(theta, dtype=float), n, axis=1))


def quadratic_start(
    model: UtilityModel,
    s_hist: FloatArray,
    theta: ArrayLike,
    s_I: FloatArray,
    n: int,
    decel_max: float,
    accel_max: float,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """(P, n) the maximiser of the second-order expansion of u at z = 0 (exp(-r^2) ~ 1 - r^2), and whether
    it is strictly inside the acceleration bounds.

    That is the linear-quadratic tracking trajectory (speed towards v_traffic, small acceleration and jerk,
    weights max(theta, 0) / scale^2): a smooth second start for the non-concave problem.
    """
    theta = np.asarray(theta, dtype=float).reshape(-1)
    active = _active_features(theta[None, :])  # a feature of weight 0 has no share in the LQ trajectory
    if active is not None:
        theta = theta[np.asarray(active)]
    st = structure_for(model, n, active)
    s_hist = np.asarray(s_hist, dtype=float)
    KT = _lq_gain(st, tuple(float(v) for v in theta))
    e = np.einsum("pi,ir->pr", s_hist, st.EhT) + st.ec
    if np.any(st.EIT):  # the interacting vehicle's share (the proximity feature)
        e = e + np.einsum("pi,ir->pr", np.asarray(s_I, dtype=float), st.EIT)
    x = -np.einsum("pr,ri->pi", e, KT)  # einsum: batch-independent rows (see objective)
    acc = np.einsum("pi,ki->pk", x, st.C[n : 2 * n]) + np.einsum("pi,ik->pk", s_hist, st.AhT)
    inside = (acc > -0.99 * decel_max).all(axis=1) & (acc < 0.99 * accel_max).all(axis=1)
    return x, inside


@functools.lru_cache(maxsize=64)
def _lq_gain(st: _Structure, theta: tuple[float, ...]) -> FloatArray:
    """(R, N) K^T of the LQ tracking trajectory x = -e K^T: K = (D^T W D)^-1 D^T W, W = max(theta, 0) / c^2."""
    n = st.n
    w = np.repeat(np.maximum(np.asarray(theta), 0.0), n) * st.inv_scale**2
    Q = st.D.T @ (w[:, None] * st.D)
    Q[np.diag_indices(n)] += 1e-9 * (1.0 + np.trace(Q) / n)
    return np.ascontiguousarray(np.linalg.solve(Q, st.D.T * w).T)


def solve_batch(
    model: UtilityModel,
    s_hist: FloatArray,
    theta: FloatArray,
    s_I: FloatArray,
    bound: FloatArray,
    x0: FloatArray,
    decel_max: float,
    accel_max: float,
    max_iter: int = 100,
    mu_init: ArrayLike | float = MU_COLD,
    lam_init: FloatArray | None = None,
    cold_x0: FloatArray | None = None,
) -> SolveResult:
    """Maximise ``theta^T sum_k phi_k`` for P problems (see the module docstring).

    ``s_hist`` (P, 3) history positions ending now; ``theta`` (P, M) per-problem weights (set the
    proximity weight to 0 when the interacting vehicle is absent); ``s_I`` (P, N) the interacting
    vehicle's positions at steps 1..N (finite; ignored where its weight is 0); ``bound`` (P,) upper
    bound on every s_k, or (P, N) one bound per step (``>= NO_BOUND``: none); ``x0`` (P, N) a strictly
    feasible start.

    Warm starts: ``lam_init`` (P, 3, N) initial multipliers (a row of NaN: none, the cold start's
    ``mu / slack``), with a small ``mu_init`` on those rows (:data:`MU_WARM`; see :func:`shifted_start`).
    With ``cold_x0`` (P, N), a row whose ``x0`` is not strictly feasible, or whose warm start (a row with
    multipliers) does not converge, is solved again from ``cold_x0`` at :data:`MU_COLD` without
    multipliers (``SolveResult.warm`` False there): a warm start changes how a problem is solved, never
    whether.  Without ``cold_x0`` an infeasible start raises ``ValueError``.
    """
    x = np.array(x0, dtype=float, order="C")
    P, n = x.shape
    s_hist = np.asarray(s_hist, dtype=float)
    s_I = np.asarray(s_I, dtype=float)
    theta = np.asarray(theta, dtype=float)
    active = _active_features(theta)
    st = structure_for(model, n, active)
    if active is not None:
        theta = np.ascontiguousarray(theta[:, np.asarray(active)])
    e = np.empty((P, st.D.shape[0]))  # z at x = 0
    affine_rows(*st.offset, _inputs(s_hist, s_I), st.ec, e)
    a0 = np.einsum("pi,ik->pk", s_hist, st.AhT)  # accelerations at x = 0
    bound = np.minimum(np.asarray(bound, dtype=float), NO_BOUND)
    bound = np.broadcast_to(bound[:, None] if bound.ndim == 1 else bound, (P, n))
    d = np.ascontiguousarray(np.concatenate([a0 + float(decel_max), float(accel_max) - a0, bound], axis=1))
    mu = np.array(np.broadcast_to(np.asarray(mu_init, dtype=float).reshape(-1), (P,)), dtype=float)
    lam0 = (np.full((P, 1), np.nan) if lam_init is None
            else np.array(np.asarray(lam_init, dtype=float).reshape(P, 3 * n), dtype=float, order="C"))
    infeasible = _infeasible(st, x, d)
    if infeasible.any():
        if cold_x0 is None:
            bad = int(np.nonzero(infeasible)[0][0])
            raise ValueError(f"solve_batch: the initial trajectory of problem {bad} is not strictly feasible")
        cold_x0 = np.asarray(cold_x0, dtype=float)
        x[infeasible] = cold_x0[infeasible]
        mu[infeasible] = MU_COLD
        if lam_init is not None:
            lam0[infeasible] = np.nan
        if _infeasible(st, x[infeasible], d[infeasible]).any():
            bad = int(np.nonzero(infeasible)[0][0])
            raise ValueError(f"solve_batch: the cold start of problem {bad} is not strictly feasible")
    theta_rows = _theta_rows(theta, n)
    # identical problems (the same target's passing problem in each of its pairs, its yield problem behind the
    # same bounds) are solved once: a problem's numbers are a function of these arrays alone
    first, inverse = _distinct_rows(s_hist, theta, bound, x, lam0, mu[:, None],
                                    None if cold_x0 is None else np.asarray(cold_x0, dtype=float),
                                    s_I if np.any(st.EIT) else None)
    if len(first) < P:
        sub = _solve_rows(st, x[first], e[first], d[first], theta_rows[first], mu[first], max_iter, lam0[first],
                          None if cold_x0 is None else np.asarray(cold_x0, dtype=float)[first], lam_init is not None)
        x_s, lam, kkt, converged, iterations, status, warm = (a[inverse] for a in sub)
        iterations[np.arange(P) != first[inverse]] = 0  # a copy: not solved again
        utility = _objective(st, s_hist[first], theta[first], s_I[first], sub[0])[inverse]
    else:
        x_s, lam, kkt, converged, iterations, status, warm = _solve_rows(
            st, x, e, d, theta_rows, mu, max_iter, lam0, None if cold_x0 is None else np.asarray(cold_x0, dtype=float),
            lam_init is not None)
        utility = _objective(st, s_hist, theta, s_I, x_s)
    if np.any(status != OK):
        bad = int(np.nonzero(status != OK)[0][0])
        raise FloatingPointError(f"solve_batch: the Newton matrix of problem {bad} is not positive definite")
    return SolveResult(
        x=x_s,
        utility=utility,
        iterations=int(iterations.max(initial=0)),
        converged=converged,
        kkt_error=kkt,
        multipliers=lam.reshape(P, 3, n),
        iteration_counts=iterations,
        warm=warm,
    )


def _infeasible(st: _Structure, x: FloatArray, d: FloatArray) -> NDArray[np.bool_]:
    """(P,) the starts ``x`` that are not strictly inside C x < d (row by row, as the kernel computes slacks)."""
    n = st.n
    ax = np.empty(x.shape)
    affine_rows(*st.accel_rows, np.ascontiguousarray(x), np.zeros(n), ax)  # A x
    return ((d[:, :n] + ax <= 0.0) | (d[:, n:2 * n] - ax <= 0.0) | (d[:, 2 * n:] - x <= 0.0)).any(axis=1)


@functools.lru_cache(maxsize=16)
def _hash_weights(width: int) -> NDArray[np.uint64]:
    """(width,) the odd random weights of :func:`_distinct_rows`' hash (fixed seed; read-only)."""
    weights = np.random.default_rng(0x5EED).integers(1, 2**63, size=width, dtype=np.uint64) | np.uint64(1)
    weights.flags.writeable = False
    return weights


def _distinct_rows(*parts: FloatArray | None) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(the first row of each distinct row of ``parts`` side by side, every row's distinct row): bit for bit.

    The parts are a problem's inputs (history, weights, bounds, starts, multipliers, barrier level, and the
    interacting vehicle's positions where a weighted feature reads them): equal inputs, equal numbers.
    """
    rows = np.ascontiguousarray(np.concatenate([np.asarray(p, dtype=float).reshape(p.shape[0], -1)
                                                for p in parts if p is not None], axis=1))
    bits = rows.view(np.uint64)
    # an exact integer hash of each row's bits (wrapping sums: equal rows, equal hashes), then equality checked
    weights = _hash_weights(bits.shape[1])
    with np.errstate(over="ignore"):
        hashes = (bits * weights).sum(axis=1, dtype=np.uint64)
    _, first, inverse = np.unique(hashes, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if np.array_equal(bits, bits[first[inverse]]):
        return first.astype(np.intp), inverse.astype(np.intp)
    data, width = rows.tobytes(), rows.dtype.itemsize * rows.shape[1]  # a collision: the rows' bytes themselves
    seen: dict[bytes, int] = {}
    firsts: list[int] = []
    inverse = np.empty(rows.shape[0], dtype=np.intp)
    for i in range(rows.shape[0]):
        j = seen.setdefault(data[i * width:(i + 1) * width], len(firsts))
        if j == len(firsts):
            firsts.append(i)
        inverse[i] = j
    return np.array(firsts, dtype=np.intp), inverse


def _solve_rows(st: _Structure, x: FloatArray, e: FloatArray, d: FloatArray, theta_rows: FloatArray, mu: FloatArray,
                max_iter: int, lam0: FloatArray, cold_x0: FloatArray | None, has_warm: bool) -> tuple[np.ndarray, ...]:
    """The kernel on prepared problems (see :func:`solve_batch`): x, lam, kkt, converged, iterations, status, warm."""
    P, n = x.shape
    x = np.array(x, order="C")
    lam = np.empty((P, 3 * n))
    kkt = np.full(P, np.inf)
    converged = np.zeros(P, dtype=bool)
    iterations = np.zeros(P, dtype=np.int64)
    status = np.zeros(P, dtype=np.int64)
    e, d, theta_rows, lam0 = (np.ascontiguousarray(a) for a in (e, d, theta_rows, lam0))
    _kernel(st, x, e, d, theta_rows, mu, max_iter, lam0, lam, kkt, converged, iterations, status)
    warm = ~np.isnan(lam0[:, 0]) if has_warm else np.zeros(P, dtype=bool)
    if cold_x0 is not None and has_warm:
        again = np.flatnonzero(warm & ((status != OK) | ~converged))
        if len(again):  # a warm start that failed: the cold start, as if there had been none
            xa = np.array(cold_x0[again], order="C")
            la, ka = np.empty((len(again), 3 * n)), np.full(len(again), np.inf)
            ca, ia, sa = np.zeros(len(again), dtype=bool), np.zeros(len(again), dtype=np.int64), np.zeros(
                len(again), dtype=np.int64)
            _kernel(st, xa, np.ascontiguousarray(e[again]), np.ascontiguousarray(d[again]),
                    np.ascontiguousarray(theta_rows[again]), np.full(len(again), MU_COLD), max_iter,
                    np.full((len(again), 1), np.nan), la, ka, ca, ia, sa)
            x[again], lam[again], kkt[again], converged[again], status[again] = xa, la, ka, ca, sa
            iterations[again] += ia
            warm[again] = False
    return x, lam, kkt, converged, iterations, status, warm


#: A batch of at least this many problems per thread is split over :func:`kernel_threads`' threads.
MIN_PROBLEMS_PER_THREAD = 32
_threads = threading.local()
_pools: dict[int, ThreadPoolExecutor] = {}
_pools_lock = threading.Lock()


@contextlib.contextmanager
def kernel_threads(threads: int) -> Iterator[None]:
    """Within the block, this thread's kernel calls split their problems over ``threads`` threads (1: none).

    The kernel runs without the GIL and every problem is solved on its own, so the numbers are those of one
    thread, bit for bit; only a process with a core to spare gains (``predict --workers 1``, not a pool's
    workers).
    """
    before = getattr(_threads, "n", 1)
    _threads.n = max(1, int(threads))
    try:
        yield
    finally:
        _threads.n = before


def _pool(threads: int) -> ThreadPoolExecutor:
    """The helper threads of a ``threads``-way split: the caller's thread is the first."""
    with _pools_lock:
        pool = _pools.get(threads)
        if pool is None:
            pool = _pools[threads] = ThreadPoolExecutor(max_workers=threads - 1, thread_name_prefix="cpt-kernel")
        return pool


def _kernel(st: _Structure, x: FloatArray, e: FloatArray, d: FloatArray, theta_rows: FloatArray, mu: FloatArray,
            max_iter: int, lam_init: FloatArray, lam: FloatArray, kkt: FloatArray, converged: NDArray[np.bool_],
            iterations: NDArray[np.int64], status: NDArray[np.int64]) -> None:
    """:func:`.interior_point.solve_problems` on the structure ``st`` (arguments as there), in parts on the
    threads of :func:`kernel_threads` where the batch is large enough."""
    mu = np.ascontiguousarray(mu)
    P = x.shape[0]
    parts = min(getattr(_threads, "n", 1), P // MIN_PROBLEMS_PER_THREAD)
    if parts <= 1:
        solve_problems(x, e, d, theta_rows, st.inv_scale, st.rows, st.cols, st.band_map, st.band_rows, st.bandwidth,
                       mu, int(max_iter), lam_init, lam, kkt, converged, iterations, status)
        return
    cuts = np.linspace(0, P, parts + 1).round().astype(int).tolist()
    per_row = lam_init.shape[0] == P

    def part(a: int, b: int) -> None:
        solve_problems(x[a:b], e[a:b], d[a:b], theta_rows[a:b], st.inv_scale, st.rows, st.cols, st.band_map,
                       st.band_rows, st.bandwidth, mu[a:b], int(max_iter), lam_init[a:b] if per_row else lam_init,
                       lam[a:b], kkt[a:b], converged[a:b], iterations[a:b], status[a:b])

    futures = [_pool(parts).submit(part, a, b) for a, b in zip(cuts[1:-1], cuts[2:], strict=True)]
    part(cuts[0], cuts[1])
    for f in futures:
        f.result()


def shifted_start(
    s_hist: FloatArray, s_hist_prev: FloatArray, x_prev: FloatArray, lam_prev: FloatArray, steps: ArrayLike, dt: float
) -> tuple[FloatArray, FloatArray]:
    """A warm start from the previous frame's solution ``steps`` (per problem, >= 0) frames of ``dt`` later.

    The previous solution's accelerations (backward differences from ``s_hist_prev`` (P, 3), ``x_prev``
    (P, N)), shifted ``steps`` steps (the last one kept), integrated from the new history ``s_hist``: a
    trajectory that continues the new present position and speed the way the previous optimum planned,
    exactly inside the acceleration bounds the previous optimum kept.  The multipliers ``lam_prev``
    (P, 3, N) shifted the same way.  Returns (x0 (P, N), lam0 (P, 3, N)); the caller checks the position
    bound (``solve_batch`` falls back to the cold start where it is violated).
    """
    s_hist, x_prev = np.asarray(s_hist, dtype=float), np.asarray(x_prev, dtype=float)
    P, n = x_prev.shape
    path = np.concatenate([np.asarray(s_hist_prev, dtype=float)[:, -2:], x_prev], axis=1)
    acc = (path[:, 2:] - 2.0 * path[:, 1:-1] + path[:, :-2]) * (1.0 / (dt * dt))  # (P, N)
    cols = np.minimum(np.arange(n)[None, :] + np.asarray(steps, dtype=np.int64).reshape(-1, 1), n - 1)
    acc = np.take_along_axis(acc, cols, axis=1)
    lam = np.take_along_axis(np.asarray(lam_prev, dtype=float).reshape(P, 3, n), cols[:, None, :], axis=2)
    v = (s_hist[:, -1] - s_hist[:, -2]) * (1.0 / dt)
    speed = v[:, None] + np.cumsum(acc, axis=1) * dt
    return s_hist[:, -1][:, None] + np.cumsum(speed, axis=1) * dt, lam


def _newton_band(st: _Structure, curv: FloatArray, sigma: FloatArray) -> FloatArray:
    """(P, N, bw + 1) lower band of the Newton matrix D^T diag(curv) D + C^T diag(sigma) C of f = -u.

    The kernel's own assembly, one problem at a time: ``curv`` (P, R) the (clipped) curvature of f along
    each Gaussian row, ``sigma`` (P, 3N) lambda / slack of each constraint row.
    """
    P, n = sigma.shape[0], st.n
    out = np.zeros((P, n * (st.bandwidth + 1)))
    sigma = np.asarray(sigma, dtype=float)
    weights = np.ascontiguousarray(np.concatenate([curv, sigma[:, :n] + sigma[:, n : 2 * n]], axis=1), dtype=float)
    for p in range(P):
        sparse_product(*st.band_map, weights[p], out[p])
    out = out.reshape(P, n, st.bandwidth + 1)
    out[:, :, 0] += sigma[:, 2 * n :]
    return out


def warm_up(model: UtilityModel | None = None) -> int:
    """Compile (or load from numba's cache) the solver kernel by solving one small problem; its iterations.

    Long-running users (the node) call it at start so that the first frame is not the one that pays
    for compilation (~8 s once per checkout, ~0.3 s to load the cache).
    """
    model = model or UtilityModel()
    n, dt = int(model.horizon), float(model.dt)
    v = max(float(model.v_traffic), 1.0)
    hist = np.array([[-40.0 - 2 * v * dt, -40.0 - v * dt, -40.0]])
    x0 = -40.0 + v * dt * np.arange(1, n + 1)[None, :]
    res = solve_batch(
        model, hist, np.array([model.theta]), np.full((1, n), 100.0), np.array([NO_BOUND]), x0,
        float(model.decel_max), float(model.decel_max),
    )
    return res.iterations
