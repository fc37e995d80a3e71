"""The compiled primal-dual interior-point kernel behind :func:`.solver.solve_batch`.

One problem at a time, in machine code (numba): over future positions x (N),

    minimize    f(x) = -sum_r theta_r exp(-(z_r / c_r)^2),   z = D x + e
    subject to  g = C x <= d                                  (slack = d - C x > 0)

by IPOPT's barrier method: Fiacco-McCormick barrier updates (kappa_eps, kappa_mu, theta_mu), a Newton
step on the primal barrier problem with primal-dual curvature ``C^T diag(lambda / slack) C``, the
fraction-to-the-boundary rule on slacks and multipliers, and Armijo backtracking on the merit
f - mu sum log(slack).  The rows of ``[D; C]`` are given sparse (each has at most 4 non-zeros: the jerk
row spans 4 positions), so the gradient, the banded Newton matrix and the step's effect on z and on the
slacks cost O(rows), and the N x N banded system is factorised by a banded Cholesky in O(N bw^2).

The Newton matrix has the exact curvature of every Gaussian term wherever that matrix is positive
definite (then the step is Newton's own and converges quadratically: a warm start near the optimum
takes 2-3 iterations).  Where it is not (a Gaussian far in its convex tail, e.g. a slow car's speed term),
the negative-curvature terms are clipped to zero (they are small next to the jerk and acceleration
curvature 1/dt^6, 1/dt^4, which keeps it positive definite); a block that is still not numerically
positive definite gets a growing ridge on its diagonal.  Clipping alone converges linearly (a factor of
about 10 per iteration near the optimum, positions to ~1e-5 m at the tolerance; issue 20).  Optimality
is judged on the exact conditions: complementarity at the final barrier level and the Newton decrement.

A problem starts from its ``x`` (strictly feasible) at barrier level ``mu_init``; its multipliers start
at ``mu / slack`` (cold) or at ``max(lam_init, mu / slack)`` where ``lam_init`` is given (a warm start
from a neighbouring problem's solution: :func:`.solver.shifted_start`).

Every problem is solved independently of the others (no shared sums), so a result never depends on
the batch it was solved in.  Compiled once per machine (``cache=True``: numba's cache under
``__pycache__``, or ``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

MU_MIN = 1e-9
TOL_COMPLEMENTARITY = 1e-8
TOL_DECREMENT = 1e-7  # Newton decrement (utility units): half of it is the utility still to gain
KAPPA_EPS = 10.0
KAPPA_MU = 0.2
THETA_MU = 1.5
ARMIJO = 1e-4
TAU_MIN = 0.99  # fraction to the boundary: max(TAU_MIN, 1 - mu)
BACKTRACKS = 17  # step fractions 1, 1/2, .. 2^-16 of the longest step inside the boundary
LOG_BLOCK = 8  # sum log(slack) as the log of products of 8 slacks (each in (0, 1e6 + 40]: no overflow)
RIDGES = (1e-12, 1e-9, 1e-6)  # tried in turn on a Newton matrix that is not numerically positive definite

#: Status codes of :func:`solve_problems`, per problem.
OK, NOT_POSITIVE_DEFINITE = 0, 1


@numba.njit(cache=True, nogil=True, error_model="numpy")
def sparse_product(ptr: np.ndarray, idx: np.ndarray, val: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = S x for S in CSR form (``ptr``, ``idx``, ``val``): each entry a fixed-order sum."""
    for i in range(out.shape[0]):
        t = 0.0
        for k in range(ptr[i], ptr[i + 1]):
            t += val[k] * x[idx[k]]
        out[i] = t


@numba.njit(cache=True, nogil=True, error_model="numpy")
def affine_rows(
    ptr: np.ndarray, idx: np.ndarray, val: np.ndarray, inputs: np.ndarray, const: np.ndarray, out: np.ndarray
) -> None:
    """out[p] = S inputs[p] + const for every row p (S in CSR form)."""
    for p in range(inputs.shape[0]):
        sparse_product(ptr, idx, val, inputs[p], out[p])
        for r in range(out.shape[1]):
            out[p, r] += const[r]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def gaussian_utilities(z: np.ndarray, theta_rows: np.ndarray, inv_scale: np.ndarray, out: np.ndarray) -> None:
    """out[p] = sum_r theta_r exp(-(z_r / c_r)^2): u of eq. ``linear_cost`` from the feature arguments."""
    for p in range(z.shape[0]):
        u = 0.0
        for r in range(z.shape[1]):
            if theta_rows[p, r] != 0.0:
                zr = z[p, r] * inv_scale[r]
                u += theta_rows[p, r] * math.exp(-zr * zr)
        out[p] = u


@numba.njit(cache=True, nogil=True, error_model="numpy")
def band_cholesky(band: np.ndarray, factor: np.ndarray) -> bool:
    """The lower Cholesky factor of a banded SPD matrix (both in lower band storage); False if not PD.

    L[i, j] = factor[j, i - j] below the diagonal, and ``factor[j, 0] = 1 / L[j, j]`` (one division per
    column); fails like LAPACK ``dpbtrf`` on a pivot that is not > 0 (or NaN).
    """
    n, w = band.shape
    bw = w - 1
    for j in range(n):
        s = band[j, 0]
        for m in range(max(0, j - bw), j):
            s -= factor[m, j - m] ** 2
        if not s > 0.0:
            return False
        inv = 1.0 / math.sqrt(s)
        factor[j, 0] = inv
        for i in range(j + 1, min(n, j + bw + 1)):
            t = band[j, i - j]
            for m in range(max(0, i - bw), j):
                t -= factor[m, i - m] * factor[m, j - m]
            factor[j, i - j] = t * inv
    return True


@numba.njit(cache=True, nogil=True, error_model="numpy")
def band_solve(factor: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> None:
    """out = (L L^T)^-1 rhs for the factor of :func:`band_cholesky`."""
    n, w = factor.shape
    bw = w - 1
    for i in range(n):
        t = rhs[i]
        for m in range(max(0, i - bw), i):
            t -= factor[m, i - m] * out[m]
        out[i] = t * factor[i, 0]
    for i in range(n - 1, -1, -1):
        t = out[i]
        for k in range(i + 1, min(n, i + bw + 1)):
            t -= factor[i, k - i] * out[k]
        out[i] = t * factor[i, 0]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _merit_terms(
    z: np.ndarray, dz: np.ndarray, slack: np.ndarray, dg: np.ndarray, alpha: float,
    theta: np.ndarray, ic2: np.ndarray, zt: np.ndarray, st: np.ndarray, phit: np.ndarray,
) -> tuple[float, float]:
    """f and sum log(slack) at the trial step ``alpha`` (trial z, slacks and theta phi into zt, st, phit)."""
    f = 0.0
    for r in range(z.shape[0]):
        zr = z[r] + alpha * dz[r]
        zt[r] = zr
        if theta[r] != 0.0:
            p = theta[r] * math.exp(-zr * zr * ic2[r])
            phit[r] = p
            f -= p
        else:
            phit[r] = 0.0
    logs, prod = 0.0, 1.0
    for k in range(slack.shape[0]):
        s = slack[k] - alpha * dg[k]
        st[k] = s
        prod *= s
        if k % LOG_BLOCK == LOG_BLOCK - 1:
            logs += math.log(prod)
            prod = 1.0
    return f, logs + math.log(prod)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def solve_problems(
    x: np.ndarray,
    e: np.ndarray,
    d: np.ndarray,
    theta_rows: np.ndarray,
    inv_scale: np.ndarray,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray],
    cols: tuple[np.ndarray, np.ndarray, np.ndarray],
    band_map: tuple[np.ndarray, np.ndarray, np.ndarray],
    band_rows: tuple[np.ndarray, np.ndarray, np.ndarray],
    bandwidth: int,
    mu_init: np.ndarray,
    max_iter: int,
    lam_init: np.ndarray,
    lam_out: np.ndarray,
    kkt_out: np.ndarray,
    converged: np.ndarray,
    iterations: np.ndarray,
    status: np.ndarray,
) -> None:
    """Solve P problems in turn; ``x`` (P, N) holds strictly feasible starts and receives the solutions.

    ``e`` (P, R) feature arguments at x = 0; ``d`` (P, 3N) right-hand sides of the constraints
    C x <= d with C = [-A; A; I] (acceleration at least -decel, at most accel, position at most the
    bound); ``theta_rows`` (P, R) each row's weight.  Sparse maps, each CSR ``(ptr, idx, val)``:
    ``rows`` the R + N rows of [D; A], ``cols`` their transpose, ``band_map`` the lower band storage
    (flattened ``band[j, k]``) of [D; A]^T diag(w) [D; A] as a linear map of the row weights w, and
    ``band_rows`` its transpose (the band entries each row weight adds to).  ``lam_init`` (P, 3N): each
    problem's initial multipliers, or NaN in column 0 for a cold start (P may be 1 for all cold).  The
    sign structure of C is used directly: C x = (-A x, A x, x), C^T q = A^T (q_hi - q_lo) + q_bound,
    C^T diag(s) C = A^T diag(s_lo + s_hi) A + diag(s_bound).
    Outputs per problem: multipliers, KKT error at the last check, converged, iterations, status.
    """
    P, n = x.shape
    R, G = e.shape[1], d.shape[1]
    ic2 = inv_scale * inv_scale
    two_ic2 = 2.0 * ic2
    four_ic4 = 4.0 * ic2 * ic2
    w = bandwidth + 1
    zs = np.empty(R + n)  # [D; A] x
    z = np.empty(R)
    zt = np.empty(R)
    dzs = np.empty(R + n)  # [D; A] dx
    dz = dzs[:R]  # z changes by dz
    dg = np.empty(G)  # the slacks change by -dg = -C dx
    phi = np.empty(R)
    phit = np.empty(R)
    q = np.empty(R + n)  # row weights of a gradient
    curv = np.empty(R)  # exact curvature of f along each Gaussian row (may be < 0)
    band_ex = np.empty((n, w))
    band_ex_flat = band_ex.reshape(n * w)
    wts = np.empty(R + n)  # row weights of the Newton matrix: clipped curvature, lambda / slack
    slack = np.empty(G)
    st = np.empty(G)
    lam = np.empty(G)
    dlam = np.empty(G)
    grad = np.empty(n)
    dx = np.empty(n)
    band = np.empty((n, w))
    band_flat = band.reshape(n * w)
    factor = np.empty((n, w))
    diag = np.empty(n)
    for p in range(P):
        xp, theta = x[p], theta_rows[p]
        mu = mu_init[p]
        gscale = 1.0
        for r in range(R):
            gscale = max(gscale, abs(theta[r]))
        sparse_product(rows[0], rows[1], rows[2], xp, zs)
        f_now = 0.0
        for r in range(R):
            zr = zs[r] + e[p, r]
            z[r] = zr
            phi[r] = theta[r] * math.exp(-zr * zr * ic2[r]) if theta[r] != 0.0 else 0.0
            f_now -= phi[r]
        for k in range(n):
            slack[k] = d[p, k] + zs[R + k]
            slack[n + k] = d[p, n + k] - zs[R + k]
            slack[2 * n + k] = d[p, 2 * n + k] - xp[k]
        logs_now, prod = 0.0, 1.0
        warm = not math.isnan(lam_init[p, 0])
        for k in range(G):
            lam[k] = max(lam_init[p, k], mu / slack[k]) if warm else mu / slack[k]
            prod *= slack[k]
            if k % LOG_BLOCK == LOG_BLOCK - 1:
                logs_now += math.log(prod)
                prod = 1.0
        logs_now += math.log(prod)
        kkt = math.inf
        status[p] = OK
        it = 0
        while it < max_iter:
            it += 1
            # gradient of f and of the Lagrangian f + lambda^T (C x - d); the Newton matrix's row weights
            cmax = 0.0
            concave = True  # every Gaussian row has curvature >= 0 (f = -u): the clipped matrix is the exact one
            for r in range(R):
                q[r] = phi[r] * z[r] * two_ic2[r]
                c = phi[r] * (two_ic2[r] - four_ic4[r] * z[r] * z[r])
                curv[r] = c
                if c < 0.0:
                    concave = False
                wts[r] = max(c, 0.0)
            for k in range(G):
                cmax = max(cmax, slack[k] * lam[k])
            for k in range(n):
                q[R + k] = lam[n + k] - lam[k]
                wts[R + k] = lam[k] / slack[k] + lam[n + k] / slack[n + k]
            sparse_product(cols[0], cols[1], cols[2], q, grad)
            sparse_product(band_map[0], band_map[1], band_map[2], wts, band_flat)
            for k in range(n):
                grad[k] += lam[2 * n + k]
                band[k, 0] += lam[2 * n + k] / slack[2 * n + k]
            dual = 0.0  # scaled dual infeasibility
            for j in range(n):
                dual = max(dual, grad[j] * grad[j] / (band[j, 0] * gscale))
            # barrier parameter: decrease while the barrier problem is solved well enough (IPOPT's rule)
            while mu > MU_MIN:
                err = dual
                for k in range(G):
                    err = max(err, abs(slack[k] * lam[k] - mu))
                if err > KAPPA_EPS * mu:
                    break
                mu = max(MU_MIN, min(KAPPA_MU * mu, mu**THETA_MU))
            # gradient of the barrier function f - mu sum log(slack)
            for k in range(n):
                q[R + k] = mu / slack[n + k] - mu / slack[k]
            sparse_product(cols[0], cols[1], cols[2], q, grad)
            for k in range(n):
                grad[k] += mu / slack[2 * n + k]
            # Newton step: (D^T diag(curv) D + C^T diag(lambda / slack) C) dx = -grad, with the exact curvature
            # where that matrix is positive definite (quadratic convergence), else the clipped one
            factored = False
            if not concave:
                band_ex_flat[:] = band_flat
                for r in range(R):
                    if curv[r] < 0.0:  # the clipped rows' own (negative) share of the band
                        for k in range(band_rows[0][r], band_rows[0][r + 1]):
                            band_ex_flat[band_rows[1][k]] += band_rows[2][k] * curv[r]
                factored = band_cholesky(band_ex, factor)
            if not factored:
                factored = band_cholesky(band, factor)
            if not factored:
                diag[:] = band[:, 0]
                for ridge in RIDGES:
                    for j in range(n):
                        band[j, 0] = diag[j] + ridge * (1.0 + abs(diag[j]))
                    factored = band_cholesky(band, factor)
                    if factored:
                        break
            if not factored:
                status[p] = NOT_POSITIVE_DEFINITE
                break
            for j in range(n):
                grad[j] = -grad[j]
            band_solve(factor, grad, dx)
            slope = 0.0
            for j in range(n):
                slope -= grad[j] * dx[j]
            # converged: complementarity at the final barrier level and a Newton decrement (-slope, twice the
            # merit still to gain) below tolerance; the step is still taken
            kkt = max(cmax, -slope)
            done = mu <= MU_MIN and cmax <= TOL_COMPLEMENTARITY and -slope <= TOL_DECREMENT
            sparse_product(rows[0], rows[1], rows[2], dx, dzs)
            for k in range(n):
                dg[k] = -dzs[R + k]
                dg[n + k] = dzs[R + k]
                dg[2 * n + k] = dx[k]
            tau = max(TAU_MIN, 1.0 - mu)
            ratio = tau
            for k in range(G):
                ratio = max(ratio, dg[k] / slack[k])
            alpha = tau / ratio  # the longest step keeping every slack above (1 - tau) of its value
            # Armijo backtracking on the barrier merit f - mu sum log(slack)
            merit0 = f_now - mu * logs_now
            accepted = False
            f_t, logs_t = 0.0, 0.0
            for _ in range(BACKTRACKS):
                f_t, logs_t = _merit_terms(z, dz, slack, dg, alpha, theta, ic2, zt, st, phit)
                if f_t - mu * logs_t <= merit0 + ARMIJO * alpha * slope:
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:
                alpha *= 2.0  # the shortest step tried: kept if it does not increase the merit (round-off)
                if not f_t - mu * logs_t <= merit0 + 1e-13 * abs(merit0):
                    alpha = 0.0
                    f_t, logs_t = _merit_terms(z, dz, slack, dg, alpha, theta, ic2, zt, st, phit)
            # multipliers: Newton step on slack * lambda = mu, with their own fraction to the boundary
            ratio = tau
            for k in range(G):
                dlam[k] = (mu - slack[k] * lam[k] + lam[k] * dg[k]) / slack[k]
                ratio = max(ratio, -dlam[k] / lam[k])
            alpha_d = tau / ratio
            for j in range(n):
                xp[j] += alpha * dx[j]
            z[:], slack[:], phi[:] = zt, st, phit  # slacks updated, not recomputed from x: exact positivity
            for k in range(G):
                lam[k] += alpha_d * dlam[k]
            f_now, logs_now = f_t, logs_t
            if done:
                converged[p] = True
                break
        lam_out[p] = lam
        kkt_out[p] = kkt
        iterations[p] = it
