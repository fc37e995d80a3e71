"""The interactive model's decision: closed-form two-outcome CPT value, belief, ASC, and its fit."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from cpt_predictor.model.decision import (
    CptParameters,
    InteractionParameters,
    belief_interacting_yields,
    decide_outcomes,
)
from cpt_predictor.model.prospect import prospect_value, two_outcome_value
from cpt_predictor.pair.cpt_fit import INTERACTIVE_EUT_FREE, fit_belief, fit_interactive
from cpt_predictor.pair.pair_model import PairInputs, predict_from_inputs

finite = st.floats(-50, 50)


@settings(max_examples=200, deadline=None)
@given(finite, finite, st.floats(0, 1), st.floats(-5, 5), st.floats(0.3, 1), st.floats(0.3, 1), st.floats(1, 3),
       st.floats(0.3, 1), st.floats(0.3, 1))
@example(-4.0, 0.0, 2.978657773835932e-26, 0.0, 1.0, 1.0, 1.0, 1.0, 0.375)  # a p lost by 1 - (1 - p): w-(p) ~ 3e-10
def test_two_outcome_value_is_the_rank_dependent_prospect_value(u1, u2, p, u0, a, b, lam, g, d):
    closed = two_outcome_value(u1, u2, p, u0, a, b, lam, g, d)
    general = prospect_value(np.array([u1, u2]), np.array([p, 1 - p]), u0, a, b, lam, g, d)
    assert closed == pytest.approx(general, rel=1e-9, abs=1e-9)


def test_decide_outcomes_prefers_passing_more_the_more_likely_the_other_yields():
    cpt = CptParameters(alpha=0.9, gamma=0.6, delta=0.7, temperature=2.0, asc_yield=1.0)
    p = np.linspace(0.01, 0.99, 50)
    d = decide_outcomes(np.zeros(50), np.full(50, -20.0), np.full(50, -5.0), p, cpt)
    assert np.all(np.diff(d.p_pass) > 0)
    shifted = decide_outcomes(np.zeros(50), np.full(50, -20.0), np.full(50, -5.0), p, replace(cpt, asc_yield=3.0))
    assert np.all(shifted.p_pass < d.p_pass)  # a larger constant of yielding makes yielding more attractive


def test_reference_shift_is_the_free_driving_utility():
    cpt = CptParameters(alpha=0.8, beta=0.8, lam=2.0, gamma=0.6, delta=0.7)
    u_py, u_ny, u_y = np.array([120.0]), np.array([90.0]), np.array([110.0])
    a = decide_outcomes(u_py, u_ny, u_y, np.array([0.4]), cpt, reference=u_py)
    b = decide_outcomes(u_py - 120.0, u_ny - 120.0, u_y - 120.0, np.array([0.4]), cpt)
    assert a.p_pass[0] == pytest.approx(b.p_pass[0])


def test_belief_rises_with_the_arrival_gap_and_stays_a_probability():
    params = InteractionParameters(belief_gap=1.5, belief_intercept=-0.5)
    gap = np.linspace(-20, 20, 41)
    p = belief_interacting_yields(np.zeros(41), gap, np.full(41, 10.0), np.full(41, 5.0), np.full(41, 20.0),
                                  np.full(41, 8.0), params)
    assert np.all((p > 0) & (p < 1)) and np.all(np.diff(p) >= 0)
    assert p[0] == p[5]  # the gap is clipped at +-10 s


def synthetic_inputs(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    d_T, d_I = rng.uniform(2, 40, n), rng.uniform(2, 60, n)
    v_T, v_I = rng.uniform(0, 10, n), rng.uniform(1, 10, n)
    t_T = d_T / np.maximum(v_T, 2.0)
    t_I = d_I / v_I
    t_in = np.maximum(t_T - 0.5, 0.0)
    return PairInputs(
        u_pass_yield=rng.uniform(110, 130, n), u_pass_noyield=rng.uniform(90, 105, n),
        u_yield=rng.uniform(95, 125, n), ttc_target=t_T, ttc_interacting=t_I,
        p_interacting_yields=np.full(n, 0.5), s_target=-d_T, s_interacting=-d_I, v_target=v_T,
        v_interacting=v_I, t_target=t_T, t_interacting=t_I, t_target_in=t_in, t_target_out=t_T + 0.5,
        t_brake_in=np.where(d_T < 8, t_in, 10.0), t_brake_out=np.where(d_T < 8, 10.0, 10.0),
        t_interacting_in=np.maximum(t_I - 0.5, 0), t_interacting_out=np.minimum(t_I + 0.5, 10.0),
        lookahead_s=np.full(n, 10.0), bound_s=np.full(n, -3.0),
    )


def test_fit_interactive_recovers_a_known_model_s_decisions():
    inputs = synthetic_inputs()
    truth_cpt = CptParameters(temperature=3.0, asc_yield=2.0)
    truth = InteractionParameters(wait_weight=-2.0, occupancy_weight=-20.0, headway_s=1.0, belief_gap=1.2,
                                  belief_intercept=-0.5, belief_d_target=-1.0)
    p = predict_from_inputs(inputs, truth_cpt, truth).p_pass
    y = np.random.default_rng(1).uniform(size=len(p)) < p
    fit = fit_interactive(inputs, y, stages=(INTERACTIVE_EUT_FREE,))
    p_fit = predict_from_inputs(inputs, fit.params, fit.interaction).p_pass
    truth_loss = float(-np.mean(np.where(y, np.log(p), np.log1p(-p))))
    assert fit.loss <= truth_loss + 1e-3  # at least as good as the truth on its own sample
    assert np.corrcoef(p, p_fit)[0, 1] > 0.95
    assert fit.interaction.belief_gap > 0 and fit.interaction.wait_weight <= 0


def test_fit_belief_is_the_logistic_regression_of_who_went_first():
    inputs = synthetic_inputs(seed=2)
    gap = inputs.t_interacting - inputs.t_target
    y = np.random.default_rng(3).uniform(size=len(gap)) < 1 / (1 + np.exp(-(2.0 * np.clip(gap, -10, 10) - 1.0)))
    params = fit_belief(inputs, y, InteractionParameters(), ("belief_intercept", "belief_gap"))
    assert params.belief_gap == pytest.approx(2.0, rel=0.2)
    assert params.belief_intercept == pytest.approx(-1.0, abs=0.3)


def test_a_tight_belief_prior_holds_the_belief_at_its_prior_mean():
    inputs = synthetic_inputs(n=300, seed=5)
    y = (inputs.t_interacting - inputs.t_target) > 1.0
    fit = fit_interactive(inputs, y, stages=(INTERACTIVE_EUT_FREE,), belief_prior_sd=1e-3)
    prior = InteractionParameters()
    for k in ("belief_intercept", "belief_gap", "belief_d_target", "belief_v_interacting"):
        assert getattr(fit.interaction, k) == pytest.approx(getattr(prior, k), abs=0.05)
    free = fit_interactive(inputs, y, stages=(INTERACTIVE_EUT_FREE,), belief_prior_sd=None)
    assert abs(free.interaction.belief_gap - prior.belief_gap) > 0.05  # the data alone move it
