"""The compiled interior-point kernel's building blocks against numpy / scipy, and its failure paths."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility.interior_point import band_cholesky, band_solve, sparse_product
from cpt_predictor.utility.solver import NO_BOUND, solve_batch, structure_for, warm_up
from cpt_predictor.utility.trajectories import constant_speed_positions

N, BW = 30, 3


def _band(M: np.ndarray, bw: int) -> np.ndarray:
    """Lower band storage band[j, k] = M[j + k, j] (zeros past the end)."""
    n = M.shape[0]
    out = np.zeros((n, bw + 1))
    for k in range(bw + 1):
        out[: n - k, k] = np.diagonal(M, -k)
    return out


def _random_spd_band(rng: np.random.Generator, n: int, bw: int) -> np.ndarray:
    L = np.tril(np.triu(rng.normal(scale=0.3, size=(n, n)), -bw))
    L[np.diag_indices(n)] = rng.uniform(0.5, 2.0, n)
    return L @ L.T  # banded with bw sub-diagonals


def test_band_cholesky_solves_like_numpy():
    rng = np.random.default_rng(0)
    for _ in range(20):
        M = _random_spd_band(rng, N, BW)
        b = rng.normal(size=N)
        factor, x = np.zeros((N, BW + 1)), np.zeros(N)
        assert band_cholesky(_band(M, BW), factor)
        band_solve(factor, b, x)
        np.testing.assert_allclose(x, np.linalg.solve(M, b), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(M @ x, b, atol=1e-10)
        L = np.linalg.cholesky(M)
        np.testing.assert_allclose(1.0 / factor[:, 0], np.diag(L), rtol=1e-10)
        np.testing.assert_allclose(factor[: N - 1, 1], np.diagonal(L, -1), rtol=1e-9, atol=1e-12)


def test_band_cholesky_rejects_indefinite_and_nan():
    M = np.eye(N)
    M[5, 5] = -1.0
    assert not band_cholesky(_band(M, BW), np.zeros((N, BW + 1)))
    M[5, 5] = np.nan
    assert not band_cholesky(_band(M, BW), np.zeros((N, BW + 1)))


def test_sparse_product_matches_scipy():
    rng = np.random.default_rng(1)
    A = sp.random(40, 25, density=0.2, random_state=2, format="csr")
    x, out = rng.normal(size=25), np.zeros(40)
    sparse_product(A.indptr.astype(np.int64), A.indices.astype(np.int64), A.data, x, out)
    np.testing.assert_allclose(out, A @ x, rtol=1e-13, atol=1e-15)


def test_structure_tables_reproduce_the_dense_maps():
    st = structure_for(UtilityModel(), N)
    rows = np.concatenate([st.D, st.C[N : 2 * N]])  # [D; A]: C = [-A; A; I] is applied through A
    ptr, idx, val = st.rows
    np.testing.assert_array_equal(sp.csr_matrix((val, idx, ptr), shape=rows.shape).toarray(), rows)
    ptr, idx, val = st.cols
    np.testing.assert_array_equal(sp.csr_matrix((val, idx, ptr), shape=rows.T.shape).toarray(), rows.T)
    assert st.bandwidth == BW


def test_solutions_do_not_depend_on_the_batch():
    """Each problem is solved on its own: any subset, any order, gives the same bits (on this machine:
    both solves run here; no fastmath, so vectorised and scalar rows round alike)."""
    model = UtilityModel()
    rng = np.random.default_rng(3)
    B = 12
    s0, v0 = rng.uniform(-40, -5, B), rng.uniform(0, 10, B)
    hist = np.stack([s0 - 2 * v0 * model.dt, s0 - v0 * model.dt, s0], axis=1)
    s_I = constant_speed_positions(rng.uniform(-50, -5, B), rng.uniform(0, 10, B), N, model.dt)
    x0 = constant_speed_positions(s0, v0, N, model.dt)
    theta = np.tile(model.theta, (B, 1))
    bound = np.full(B, NO_BOUND)
    whole = solve_batch(model, hist, theta, s_I, bound, x0, 6.0, 6.0)
    order = rng.permutation(B)[:5]
    part = solve_batch(model, hist[order], theta[order], s_I[order], bound[order], x0[order], 6.0, 6.0)
    np.testing.assert_array_equal(part.x, whole.x[order])
    np.testing.assert_array_equal(part.utility, whole.utility[order])
    assert whole.converged.all()


def test_a_newton_matrix_beyond_repair_raises():
    """NaN data make every Newton matrix fail even with the largest ridge: a clear error, not garbage."""
    model = UtilityModel()
    hist = np.array([[-20.2, -20.1, -20.0]])
    x0 = constant_speed_positions(np.array([-20.0]), np.array([1.0]), N, model.dt)
    theta = np.array([[np.nan] + list(model.theta[1:])])
    with pytest.raises(FloatingPointError, match="not positive definite"):
        solve_batch(model, hist, theta, np.zeros((1, N)), np.array([NO_BOUND]), x0, 6.0, 6.0)


def test_warm_up_solves():
    assert 1 <= warm_up() < 100


def test_distinct_rows_are_found_bit_for_bit():
    """Identical problems are solved once: rows equal in every bit share a slot, any other bit makes a new one."""
    from cpt_predictor.utility.solver import _distinct_rows

    rng = np.random.default_rng(11)
    base = rng.normal(size=(40, 7))
    base[3, 2], base[5, 1], base[6, 0] = np.nan, -0.0, 0.0
    pick = rng.integers(0, 40, size=300)
    a, b = base[pick], base[pick, :2].copy()
    b[::7, 1] = np.nextafter(b[::7, 1], np.inf)  # one ulp: another problem
    first, inverse = _distinct_rows(a, None, b)
    rows = np.concatenate([a, b], axis=1)
    keys = [r.tobytes() for r in rows]
    assert [keys[i] for i in first[inverse]] == keys  # each row's slot holds its own bits
    assert len(first) == len(set(keys)) and len(set(first[inverse].tolist())) == len(first)
    assert all(i == keys.index(keys[i]) for i in first)  # the first row of each
