"""The pass/yield model, p_Iy and the TTC rule (section III and eqs. TTC_cal/TTC_model)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.model.decision import (
    TTC_MAX_S,
    CptParameters,
    Weighting,
    decide,
    prob_interacting_yields,
    prob_pass_from_values,
    time_to_conflict,
    ttc_rule_prob_pass,
    value_pass,
    value_yield,
)
from cpt_predictor.model.prospect import weight

PAPER = CptParameters(alpha=0.9827, gamma=0.6742)
EQ12 = CptParameters(alpha=0.9827, gamma=0.6742, weighting=Weighting.PAPER_EQ12)


def test_ttc_basic_and_edge_cases():
    np.testing.assert_allclose(time_to_conflict([-20.0, -10.0], [10.0, 2.0]), [2.0, 5.0])
    # Past or at the conflict point: arrived.
    assert time_to_conflict(3.0, 5.0) == 0.0
    assert time_to_conflict(0.0, 0.0) == 0.0
    # Stopped, reversing, or nearly stopped: capped, never inf or NaN.
    ttc = time_to_conflict([-10.0, -10.0, -10.0, -1e9], [0.0, -1.0, 1e-12, 1.0])
    np.testing.assert_array_equal(ttc, [TTC_MAX_S] * 4)


def test_p_iy_and_ttc_rule():
    # Target ahead in time -> the interacting vehicle likely yields.
    assert prob_interacting_yields(1.0, 5.0) == pytest.approx(1 / (1 + np.exp(1.0 - 5.0)))
    assert prob_interacting_yields(2.0, 2.0) == 0.5
    assert ttc_rule_prob_pass(5.0, 1.0) == pytest.approx(1 / (1 + np.exp(4.0)))
    # Both stopped: capped TTCs are equal -> 0.5, no NaN.
    ttc = time_to_conflict([-5.0, -5.0], [0.0, 0.0])
    assert prob_interacting_yields(ttc[0], ttc[1]) == 0.5


def test_rank_dependent_pass_value_hand_computed():
    p = 0.3
    v = value_pass(10.0, 4.0, p, PAPER)
    w = weight(p, PAPER.gamma)
    assert v == pytest.approx(10.0**PAPER.alpha * w + 4.0**PAPER.alpha * (1 - w))


def test_paper_eq12_pass_value_hand_computed():
    p = 0.3
    v = value_pass(10.0, 4.0, p, EQ12)
    w = weight(p, EQ12.gamma)
    assert v == pytest.approx(10.0**EQ12.alpha * (1 - w) + 4.0**EQ12.alpha * w)


@settings(max_examples=300, deadline=None)
@given(st.floats(0, 100), st.floats(0, 100), st.floats(0, 1), st.floats(0.3, 1), st.floats(0.3, 1))
def test_weighting_modes_differ_exactly_as_notes_say(u_a, u_b, p, alpha, gamma):
    # docs/model.md, point 1: all gains, u_py >= u_pny: difference (v(u_py) - v(u_pny)) (2 w+(p) - 1).
    u_py, u_pny = max(u_a, u_b), min(u_a, u_b)
    rank = value_pass(u_py, u_pny, p, CptParameters(alpha=alpha, gamma=gamma))
    eq12 = value_pass(u_py, u_pny, p, CptParameters(alpha=alpha, gamma=gamma, weighting="paper_eq12"))
    expected = (u_py**alpha - u_pny**alpha) * (2 * weight(p, gamma) - 1)
    assert rank - eq12 == pytest.approx(expected, abs=1e-9 * max(1.0, u_py))


def test_weighting_modes_agree_only_in_the_degenerate_cases():
    # Equal utilities, or w+(p) = 1/2 (p = 0.5 at gamma = 1): identical.
    assert value_pass(5.0, 5.0, 0.2, PAPER) == pytest.approx(value_pass(5.0, 5.0, 0.2, EQ12))
    eut = CptParameters()
    eut12 = CptParameters(weighting=Weighting.PAPER_EQ12)
    assert value_pass(9.0, 1.0, 0.5, eut) == pytest.approx(value_pass(9.0, 1.0, 0.5, eut12))
    # Otherwise they differ, and in opposite directions around w+(p) = 1/2.
    assert value_pass(9.0, 1.0, 0.9, PAPER) > value_pass(9.0, 1.0, 0.9, EQ12)
    assert value_pass(9.0, 1.0, 0.1, PAPER) < value_pass(9.0, 1.0, 0.1, EQ12)


def test_rank_dependent_sorts_when_noyield_is_better():
    # If braking happens to be better than passing freely (odd utilities), the rule re-ranks.
    p = 0.8
    v = value_pass(2.0, 6.0, p, PAPER)
    w = weight(1 - p, PAPER.gamma)
    assert v == pytest.approx(6.0**PAPER.alpha * w + 2.0**PAPER.alpha * (1 - w))


def test_eut_pass_value_is_expectation():
    eut = CptParameters.expected_utility()
    assert value_pass(10.0, -2.0, 0.25, eut) == pytest.approx(0.25 * 10 + 0.75 * -2)
    assert value_yield(3.5, eut) == pytest.approx(3.5)


def test_softmax_and_temperature():
    assert prob_pass_from_values(2.0, 1.0) == pytest.approx(1 / (1 + np.exp(-1.0)))
    assert prob_pass_from_values(2.0, 1.0, temperature=0.5) == pytest.approx(1 / (1 + np.exp(-2.0)))
    assert prob_pass_from_values(1e6, -1e6) == 1.0
    assert prob_pass_from_values(-1e6, 1e6) == 0.0


def test_decide_vectorized_and_consistent():
    rng = np.random.default_rng(1)
    u = rng.uniform(0, 20, size=(3, 100))
    p_iy = rng.uniform(0, 1, 100)
    d = decide(u[0], u[1], u[2], p_iy, PAPER)
    assert d.p_pass.shape == (100,)
    np.testing.assert_allclose(d.p_pass + d.p_yield, 1.0)
    np.testing.assert_allclose(d.p_pass, prob_pass_from_values(d.v_pass, d.v_yield))
    for i in (0, 17, 99):
        assert d.v_pass[i] == pytest.approx(value_pass(u[0, i], u[1, i], p_iy[i], PAPER))


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-1e4, 1e4),
    st.floats(-1e4, 1e4),
    st.floats(-1e4, 1e4),
    st.floats(0, 1),
    st.floats(0.05, 1),
    st.floats(0.05, 1),
    st.floats(1, 10),
    st.floats(-10, 10),
    st.floats(0.01, 100),
    st.sampled_from(list(Weighting)),
)
def test_prob_pass_in_unit_interval_never_nan(u_py, u_pny, u_y, p, alpha, gamma, lam, u0, temp, mode):
    params = CptParameters(alpha=alpha, beta=alpha, lam=lam, gamma=gamma, delta=gamma, u0=u0,
                           temperature=temp, weighting=mode)
    d = decide(u_py, u_pny, u_y, p, params)
    assert np.isfinite(d.p_pass) and 0.0 <= d.p_pass <= 1.0
