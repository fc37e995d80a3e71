"""theta by continuous inverse optimal control (section III-B-1; Levine & Koltun 2012, Laplace approximation)."""

import math

import numpy as np
import pytest

from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility import ioc
from cpt_predictor.utility.features import HISTORY, feature_sums, trajectory
from cpt_predictor.utility.ioc import feature_derivatives, fit_theta
from cpt_predictor.utility.solver import NO_BOUND, solve_batch
from cpt_predictor.utility.trajectories import constant_speed_positions

MODEL = UtilityModel()
DT, N = MODEL.dt, MODEL.horizon
TRUE = np.array([1.0, 0.5, 0.3, -0.5])


def _demos(seed, B=40, n=N, noise=5e-5, with_I=0.5):
    """Trajectories optimal for TRUE from varied initial states (acceleration bounds inactive), plus noise.

    Position noise is amplified ~4500x in the jerk (1/dt^3 with 4 terms): 0.05 mm already gives jerks
    of ~0.2 m/s^3 against the jerk scale of 2 m/s^3.
    """
    rng = np.random.default_rng(seed)
    v0, s0, a0 = rng.uniform(2, 12, B), rng.uniform(-40, -10, B), rng.uniform(-1, 1, B)
    hist = np.stack([s0 - 2 * v0 * DT + a0 * DT**2, s0 - v0 * DT, s0], axis=1)
    s_I = constant_speed_positions(rng.uniform(-30, 0, B), rng.uniform(3, 10, B), n, DT)
    has_I = rng.random(B) < with_I
    theta = np.tile(TRUE, (B, 1))
    theta[~has_I, 3] = 0.0
    model = UtilityModel(horizon=n)
    res = solve_batch(model, hist, theta, s_I, np.full(B, NO_BOUND), constant_speed_positions(s0, v0, n, DT), 1e3, 1e3)
    assert res.converged.all()
    demos = [np.r_[hist[i], res.x[i] + rng.normal(0.0, noise, n)] for i in range(B)]
    return demos, [s_I[i] if has_I[i] else None for i in range(B)]


def _cos(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(a @ b / np.linalg.norm(a) / np.linalg.norm(b))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_the_direction_of_theta(seed):
    demos, inter = _demos(seed)
    res = fit_theta(demos, MODEL, inter)
    assert res.converged, res.message
    assert res.n_demos >= 0.8 * len(demos)
    assert _cos(res.theta, TRUE) > 0.95, res.theta
    assert res.theta[3] < 0.0  # the proximity penalty is learned as such
    assert math.isfinite(res.log_likelihood)


def test_demonstrations_of_several_lengths():
    d30, i30 = _demos(4, B=20)
    d20, i20 = _demos(5, B=20, n=20)
    res = fit_theta(d30 + d20, MODEL, i30 + i20)
    assert res.converged and res.n_demos >= 32
    assert _cos(res.theta, TRUE) > 0.95


def test_proximity_weight_without_interacting_vehicles_stays_put():
    demos, _ = _demos(6, B=25, with_I=0.0)
    res = fit_theta(demos, MODEL, None, theta0=[1.0, 1.0, 1.0, -0.7])
    assert res.theta[3] == -0.7
    assert "kept at the given value: no demonstration has an interacting vehicle" in res.message
    assert _cos(res.theta[:3], TRUE[:3]) > 0.95


def test_likelihood_is_the_laplace_formula_with_exact_derivatives():
    demos, inter = _demos(7, B=3)
    groups = ioc._prepare(demos, MODEL, inter)
    theta = np.array([40.0, 20.0, 8.0, -20.0])
    total = 0.0
    for demo, s_I in zip(demos, inter, strict=True):
        G, H = feature_derivatives(demo, MODEL, s_I)
        # the derivatives are those of the feature code (central differences)
        x = np.asarray(demo)
        for j in (0, 11, N - 1):
            e = np.zeros_like(x)
            e[HISTORY + j] = 1e-6
            fd = (feature_sums(x + e, MODEL, s_I) - feature_sums(x - e, MODEL, s_I)) / 2e-6
            np.testing.assert_allclose(G[j], fd, rtol=1e-5, atol=1e-6)
        g, Hs = G @ theta, np.einsum("m,mij->ij", theta, H)
        sign, logdet = np.linalg.slogdet(-Hs)
        assert sign > 0
        total += 0.5 * g @ np.linalg.solve(Hs, g) + 0.5 * logdet - 0.5 * N * math.log(2 * math.pi)
    ll, grad, hess = ioc._log_likelihood(theta, groups, 2)
    assert ll == pytest.approx(total, rel=1e-8)
    # gradient and Hessian in theta against central differences
    h = 1e-4
    for m in range(4):
        e = np.zeros(4)
        e[m] = h
        up, gu, _ = ioc._log_likelihood(theta + e, groups, 1)
        dn, gd, _ = ioc._log_likelihood(theta - e, groups, 1)
        assert grad[m] == pytest.approx((up - dn) / (2 * h), rel=1e-4, abs=1e-6)
        np.testing.assert_allclose(hess[m], (gu - gd) / (2 * h), rtol=1e-4, atol=1e-6)
    assert np.linalg.eigvalsh(hess).max() <= 1e-9  # concave in theta


def test_not_a_local_maximum_gives_minus_infinity_and_is_left_out():
    demos, inter = _demos(8, B=10)
    groups = ioc._prepare(demos, MODEL, inter)
    assert ioc._log_likelihood(np.array([-1.0, 1.0, 1.0, 0.0]), groups, 0)[0] == -math.inf
    # fast (|v - v_traffic| > 3.5 m/s) with acceleration alternating +-5 m/s^2: every Gaussian is past its
    # inflection point, so -H is negative semi-definite for every theta >= 0 (no local maximum)
    v = 20.0 + 0.25 * (-1.0) ** np.arange(HISTORY + N - 1)
    wild = np.r_[0.0, np.cumsum(v * DT)]
    res = fit_theta([*demos, wild], MODEL, [*inter, None])
    assert res.n_demos <= 10
    assert "left out" in res.message


def test_bad_input_is_rejected():
    demos, _ = _demos(9, B=2)
    with pytest.raises(ValueError, match="at least one demonstration"):
        fit_theta([], MODEL)
    with pytest.raises(ValueError, match="demonstration 1 has shape"):
        fit_theta([demos[0], np.zeros(4)], MODEL)
    with pytest.raises(ValueError, match="demonstration 0 has a non-finite"):
        fit_theta([np.r_[np.nan, demos[0][1:]]], MODEL)
    with pytest.raises(ValueError, match="interacting trajectory 0"):
        fit_theta(demos, MODEL, [np.zeros(5), None])
    with pytest.raises(ValueError, match="interacting has 1 entries"):
        fit_theta(demos, MODEL, [None])
    with pytest.raises(ValueError, match="bounds has 2 entries"):
        fit_theta(demos, MODEL, bounds=[(0, None), (0, None)])
    # the whole K-sample interacting trajectory is accepted too
    full = np.r_[np.zeros(HISTORY), np.linspace(-20, 0, N)]
    assert fit_theta(demos, MODEL, [full, None]).n_demos >= 1
    assert trajectory(np.zeros(3), np.zeros(N)).shape == (HISTORY + N,)
