"""CPT maths: value, weighting, decision weights, prospect values (eqs. 2-8 of the paper)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.model.prospect import decision_weights, expected_utility, prospect_value, value, weight

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
unit_exp = st.floats(min_value=0.3, max_value=1.0)


def test_tversky_kahneman_1992_weights():
    assert weight(0.1, 0.61) == pytest.approx(0.186, abs=5e-4)
    assert weight(0.9, 0.61) == pytest.approx(0.712, abs=5e-4)


@pytest.mark.parametrize("gamma", [0.3, 0.5, 0.61, 0.69, 0.6742, 1.0])
def test_weight_endpoints_and_monotone(gamma):
    assert weight(0.0, gamma) == 0.0
    assert weight(1.0, gamma) == pytest.approx(1.0, abs=1e-15)
    p = np.linspace(0.0, 1.0, 2001)
    assert np.all(np.diff(weight(p, gamma)) > 0)


@pytest.mark.parametrize("gamma", [0.5, 0.61, 0.6742, 0.9])
def test_weight_is_inverse_s_below_one(gamma):
    small = np.array([0.01, 0.05, 0.1, 0.2])
    large = np.array([0.7, 0.8, 0.9, 0.99])
    assert np.all(weight(small, gamma) > small)
    assert np.all(weight(large, gamma) < large)


def test_weight_is_identity_at_gamma_one():
    p = np.linspace(0, 1, 11)
    np.testing.assert_allclose(weight(p, 1.0), p, atol=1e-15)


def test_value_function_gains_losses_and_loss_aversion():
    assert value(4.0, 0.0, 0.5) == pytest.approx(2.0)
    assert value(-4.0, 0.0, 0.5, 0.5, 2.25) == pytest.approx(-4.5)
    assert value(3.0, 1.0, 1.0) == pytest.approx(2.0)
    assert value(1.0, 1.0, 0.3, 0.3, 5.0) == 0.0
    # Steeper for losses with lambda > 1: |v(-x)| > v(x).
    x = np.linspace(0.1, 10, 50)
    assert np.all(-value(-x, 0, 0.88, 0.88, 2.25) > value(x, 0, 0.88, 0.88, 2.25))
    # Never NaN, even for fractional exponents of negative numbers.
    assert np.all(np.isfinite(value(np.linspace(-1e6, 1e6, 101), 0.0, 0.5, 0.7, 3.0)))


def test_decision_weights_hand_computed_gains():
    # Two gains 10 (p=0.2) and 5 (p=0.8), gamma 0.61: the best gets w(0.2), the other w(1) - w(0.2).
    pi = decision_weights([5.0, 10.0], [0.8, 0.2], 0.0, 0.61, 0.69)
    w02 = weight(0.2, 0.61)
    np.testing.assert_allclose(pi, [1 - w02, w02])


def test_decision_weights_hand_computed_mixed():
    # Gain 10 (p=0.3), loss -5 (p=0.7): gain gets w+(0.3), loss gets w-(0.7) (TK92 mixed prospects).
    pi = decision_weights([10.0, -5.0], [0.3, 0.7], 0.0, 0.61, 0.69)
    np.testing.assert_allclose(pi, [weight(0.3, 0.61), weight(0.7, 0.69)])


def test_decision_weights_input_order_does_not_matter():
    u = np.array([3.0, -1.0, 7.0, 0.5])
    p = np.array([0.1, 0.2, 0.3, 0.4])
    perm = np.array([2, 0, 3, 1])
    a = decision_weights(u, p, 0.0, 0.6, 0.7)
    b = decision_weights(u[perm], p[perm], 0.0, 0.6, 0.7)
    np.testing.assert_allclose(a[perm], b)


def test_vectorized_over_prospects():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(50, 3))
    p = rng.dirichlet(np.ones(3), size=50)
    batched = prospect_value(u, p, 0.1, 0.8, 0.9, 2.0, 0.6, 0.7)
    single = [prospect_value(u[i], p[i], 0.1, 0.8, 0.9, 2.0, 0.6, 0.7) for i in range(50)]
    np.testing.assert_allclose(batched, single)


@settings(max_examples=200, deadline=None)
@given(st.lists(finite, min_size=1, max_size=5), st.integers(0, 2**32 - 1), unit_exp, unit_exp)
def test_eut_equivalence(utils, seed, gamma, delta):
    u = np.array(utils)
    p = np.random.default_rng(seed).dirichlet(np.ones(len(u)))
    assert prospect_value(u, p, 0.0, 1, 1, 1, 1, 1) == pytest.approx(expected_utility(u, p), rel=1e-9, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1e3), min_size=1, max_size=6), st.integers(0, 2**32 - 1), unit_exp)
def test_all_gain_weights_sum_to_one(utils, seed, gamma):
    u = np.array(utils)
    p = np.random.default_rng(seed).dirichlet(np.ones(len(u)))
    assert decision_weights(u, p, 0.0, gamma, 0.5).sum() == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(finite, min_size=2, max_size=5),
    st.integers(0, 2**32 - 1),
    st.integers(0, 4),
    st.floats(0.0, 50.0),
    unit_exp,
    unit_exp,
    unit_exp,
    unit_exp,
    st.floats(1.0, 5.0),
)
def test_value_non_decreasing_in_each_outcome(utils, seed, which, bump, alpha, beta, gamma, delta, lam):
    u = np.array(utils)
    p = np.random.default_rng(seed).dirichlet(np.ones(len(u)))
    j = which % len(u)
    better = u.copy()
    better[j] += bump
    before = prospect_value(u, p, 0.0, alpha, beta, lam, gamma, delta)
    after = prospect_value(better, p, 0.0, alpha, beta, lam, gamma, delta)
    assert after >= before - 1e-9 * max(1.0, abs(before))
