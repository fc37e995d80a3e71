"""The conditional predictions for the ego vehicle: Pr(a_p) with the belief p_Iy fixed to 1 and to 0.

``p_pass_if_ego_yields`` = Pr(a_p | p_Iy = 1) and ``p_pass_if_ego_continues`` = Pr(a_p | p_Iy = 0): the
same prospect, V(a_y) and soft-max as ``p_pass`` (:func:`cpt_predictor.model.decision.conditional_p_pass`).

When must continues <= P(pass) <= yields hold?  V(a_y) (with its constant) does not depend on p_Iy and the
soft-max is increasing (T > 0), so the question is where V(a_p)(p_Iy) lies.  With v non-decreasing
(alpha, beta > 0, lambda >= 0: the model file admits alpha, beta in (0, 1], lambda >= 1) and the better
passing outcome h, the worse l, ``prospect.two_outcome_value`` gives

* both gains:  V = v(l) + (v(h) - v(l)) w+(p_h),
* both losses: V = v(h) + (v(l) - v(h)) w-(1 - p_h),
* mixed:       V = v(h) w+(p_h) + v(l) w-(1 - p_h),  v(h) > 0 > v(l),

and every weighting function maps [0, 1] into [0, 1] with w(0) = 0, w(1) = 1 (for any exponent in (0, 1]),
so V(a_p) always lies between v(l) (p_h = 0) and v(h) (p_h = 1): **P(pass) always lies between the two
conditionals** (rank-dependent rule).  Which one is the upper end depends on which passing outcome is
better: continues <= P(pass) <= yields exactly when u_pass_yield >= u_pass_noyield (then p_h = p_Iy).  If
also w+ and w- are non-decreasing (gamma, delta >= 0.28, the trainer's bounds) V(a_p) is non-decreasing in
p_Iy, not only bracketed.

u_pass_yield >= u_pass_noyield is what the theory expects, not what the code enforces:

* paper model: u_pny is the utility of a feasible trajectory (the passing optimum's first k0 steps, then
  braking) plus the proximity term to I, u_py the passing optimum without it; so u_py >= u_pny when
  theta_proximity <= 0 (IOC's bound) and the solver's (local) optimum is not beaten by that trajectory;
* interactive model (reference r = u_py, same order): u_ny = max(brake, carry_on) with
  carry_on = u_py + w_occ shared_pass <= u_py (w_occ <= 0) and brake = u(xi_brake) + w_wait wait +
  w_occ shared_brake, which is <= u_py when u(xi_brake) <= u_pass (w_wait, w_occ <= 0).

The modes where continues <= P(pass) <= yields need not hold (tested below by name):

1. the no-yield outcome is better than the yield outcome (u_pny > u_py; interactive: the brake branch of
   the max() above u_pass): the order is reversed, yields <= P(pass) <= continues;
2. ``weighting: paper_eq12`` (the printed pairing, w+(p_Iy) on the no-yield outcome): V(a_p) =
   v(u_py) + (v(u_pny) - v(u_py)) w+(p_Iy), so Pr(a_p | p_Iy = 1) uses v(u_pny): reversed when u_py > u_pny;
3. gamma or delta < 0.28 (the model file admits (0, 1]): w is not monotone, P(pass) is still between the
   conditionals but not monotone in p_Iy;
4. non-finite utilities: every number is NaN.
"""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import expit

from cpt_predictor.model.decision import (
    CptParameters,
    InteractionParameters,
    Weighting,
    decide,
    decide_outcomes,
    interactive_outcome_utilities,
)
from cpt_predictor.model.prospect import value
from cpt_predictor.pair.pair_model import PairInputs, predict_from_inputs

TOL = 1e-12
utility = st.floats(-200, 200)
prob = st.floats(0, 1)
cpts = st.builds(
    CptParameters, alpha=st.floats(0.05, 1), beta=st.floats(0.05, 1), lam=st.floats(1, 10),
    gamma=st.floats(0.05, 1), delta=st.floats(0.05, 1), u0=st.floats(-50, 50), temperature=st.floats(0.05, 100),
    weighting=st.sampled_from(list(Weighting)), asc_yield=st.floats(-50, 50))
rank_cpts = cpts.map(lambda c: replace(c, weighting=Weighting.RANK_DEPENDENT))
interactions = st.builds(
    InteractionParameters, wait_weight=st.floats(-200, 0), occupancy_weight=st.floats(-1000, 0),
    headway_s=st.floats(0, 10), wait_headway_s=st.floats(-5, 10), belief_intercept=st.floats(-5, 5),
    belief_gap=st.floats(-2, 2), belief_d_target=st.floats(-5, 5), belief_v_target=st.floats(-5, 5),
    belief_d_interacting=st.floats(-5, 5), belief_v_interacting=st.floats(-5, 5))
#: zone times (s): T's entry and stay along the passing optimum and the braking path, I's entry and stay
zones = st.tuples(*[st.floats(0, 10)] * 6)


def paper_inputs(u_py, u_pny, u_y, p_iy):
    """One pair of the paper's model with the given utilities and TTC belief."""
    one = lambda x: np.array([float(x)])  # noqa: E731
    return PairInputs(u_pass_yield=one(u_py), u_pass_noyield=one(u_pny), u_yield=one(u_y), ttc_target=one(2.0),
                      ttc_interacting=one(3.0), p_interacting_yields=one(p_iy), s_target=one(-10.0),
                      s_interacting=one(-20.0))


def interactive_inputs(u_pass, u_brake, u_yield_path, z):
    """One pair of the interactive model: its outcome components and zone times ``z`` (see ``zones``)."""
    one = lambda x: np.array([float(x)])  # noqa: E731
    t_in, t_stay, b_in, b_stay, i_in, i_stay = z
    return PairInputs(
        u_pass_yield=one(u_pass), u_pass_noyield=one(u_brake), u_yield=one(u_yield_path), ttc_target=one(2.0),
        ttc_interacting=one(3.0), p_interacting_yields=one(0.5), s_target=one(-10.0), s_interacting=one(-20.0),
        v_target=one(5.0), v_interacting=one(7.0), t_target=one(min(t_in + 0.5, 10.0)),
        t_interacting=one(min(i_in + 0.5, 10.0)), t_target_in=one(t_in), t_target_out=one(min(t_in + t_stay, 10.0)),
        t_brake_in=one(b_in), t_brake_out=one(min(b_in + b_stay, 10.0)), t_interacting_in=one(i_in),
        t_interacting_out=one(min(i_in + i_stay, 10.0)), lookahead_s=one(10.0), bound_s=one(-3.0))


def forced(interaction, p):
    """The interaction parameters with a belief of exactly ``p`` (0 or 1) whatever the pair."""
    return replace(interaction, belief_intercept=1e4 if p else -1e4)


def between(lo, x, hi):
    return lo - TOL <= x <= hi + TOL


def test_the_fields_exist_for_every_pair_and_travel_in_rows():
    pred = predict_from_inputs(paper_inputs(10.0, 2.0, 5.0, 0.4), CptParameters())
    row = pred.row(0)
    assert row["p_pass_if_ego_continues"] < row["p_pass"] < row["p_pass_if_ego_yields"]
    # expected utility: V(a_p) = 0.4 * 10 + 0.6 * 2 = 5.2 against V(a_y) = 5; with p_Iy = 1: 10; with 0: 2
    assert row["p_pass"] == pytest.approx(expit(0.2), abs=1e-15)
    assert (row["p_pass_if_ego_yields"], row["p_pass_if_ego_continues"]) == (expit(5.0), expit(-3.0))


# --- with p_Iy forced the numbers are the model's own --------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(utility, utility, utility, prob, cpts)
def test_paper_conditionals_are_the_prediction_with_the_belief_fixed(u_py, u_pny, u_y, p, cpt):
    pred = predict_from_inputs(paper_inputs(u_py, u_pny, u_y, p), cpt)
    at1 = predict_from_inputs(paper_inputs(u_py, u_pny, u_y, 1.0), cpt)
    at0 = predict_from_inputs(paper_inputs(u_py, u_pny, u_y, 0.0), cpt)
    assert pred.p_pass_if_ego_yields[0] == pytest.approx(at1.p_pass[0], rel=TOL, abs=TOL)
    assert pred.p_pass_if_ego_continues[0] == pytest.approx(at0.p_pass[0], rel=TOL, abs=TOL)
    assert pred.p_pass_if_ego_yields[0] == pytest.approx(decide(u_py, u_pny, u_y, 1.0, cpt).p_pass, rel=TOL, abs=TOL)
    assert pred.p_pass_if_ego_continues[0] == pytest.approx(decide(u_py, u_pny, u_y, 0.0, cpt).p_pass, rel=TOL,
                                                            abs=TOL)
    # the conditionals do not depend on the belief the pair has
    assert (pred.p_pass_if_ego_yields[0], pred.p_pass_if_ego_continues[0]) == (
        at1.p_pass_if_ego_yields[0], at0.p_pass_if_ego_continues[0])
    # a direct recomputation: sigmoid((v(u) - v(u_y)) / T), u the outcome a certain belief leaves
    v = lambda u: value(u, cpt.u0, cpt.alpha, cpt.beta, cpt.lam)  # noqa: E731
    sure, never = (u_pny, u_py) if cpt.weighting is Weighting.PAPER_EQ12 else (u_py, u_pny)
    assert pred.p_pass_if_ego_yields[0] == pytest.approx(expit((v(sure) - v(u_y)) / cpt.temperature), rel=TOL,
                                                         abs=TOL)
    assert pred.p_pass_if_ego_continues[0] == pytest.approx(expit((v(never) - v(u_y)) / cpt.temperature), rel=TOL,
                                                            abs=TOL)


@settings(max_examples=300, deadline=None)
@given(utility, utility, utility, zones, cpts, interactions)
def test_interactive_conditionals_are_the_prediction_with_the_belief_fixed(u_pass, u_brake, u_yp, z, cpt, inter):
    """The interactive model ignores ``weighting`` (always rank-dependent): so do its conditionals."""
    inputs = interactive_inputs(u_pass, u_brake, u_yp, z)
    pred = predict_from_inputs(inputs, cpt, inter)
    at1, at0 = (predict_from_inputs(inputs, cpt, forced(inter, p)) for p in (1, 0))
    assert (at1.p_interacting_yields[0], at0.p_interacting_yields[0]) == (1.0, 0.0)
    assert pred.p_pass_if_ego_yields[0] == pytest.approx(at1.p_pass[0], rel=TOL, abs=TOL)
    assert pred.p_pass_if_ego_continues[0] == pytest.approx(at0.p_pass[0], rel=TOL, abs=TOL)
    out = interactive_outcome_utilities(inputs.u_pass_yield, inputs.u_yield, inputs.u_pass_noyield,
                                        inputs.zone_times(), inter)
    r = out.pass_yield
    for p, got in ((1.0, pred.p_pass_if_ego_yields), (0.0, pred.p_pass_if_ego_continues)):
        ref = decide_outcomes(out.pass_yield, out.pass_noyield, out.yield_, p, cpt, reference=r).p_pass
        assert got[0] == pytest.approx(ref[0], rel=TOL, abs=TOL)
    # direct: V(a_p | 1) = v(u_py - r) = v(0), V(a_p | 0) = v(u_ny - r), V(a_y) = v(u_y - r) + ASC_y
    v = lambda u: value(u, cpt.u0, cpt.alpha, cpt.beta, cpt.lam)  # noqa: E731
    v_y = v(out.yield_ - r) + cpt.asc_yield
    assert pred.p_pass_if_ego_yields[0] == pytest.approx(expit((v(0.0) - v_y[0]) / cpt.temperature), rel=TOL, abs=TOL)
    assert pred.p_pass_if_ego_continues[0] == pytest.approx(
        expit((v(out.pass_noyield - r)[0] - v_y[0]) / cpt.temperature), rel=TOL, abs=TOL)


# --- the ordering ----------------------------------------------------------------------------------------------


@settings(max_examples=400, deadline=None)
@given(utility, utility, utility, prob, cpts)
def test_paper_ordering_where_the_theory_says_it_must(u_py, u_pny, u_y, p, cpt):
    """Always between the two; continues <= P <= yields iff the better passing outcome gets the weight of p_Iy."""
    pred = predict_from_inputs(paper_inputs(u_py, u_pny, u_y, p), cpt)
    y, c, pp = pred.p_pass_if_ego_yields[0], pred.p_pass_if_ego_continues[0], pred.p_pass[0]
    assert between(min(y, c), pp, max(y, c))
    rank = cpt.weighting is Weighting.RANK_DEPENDENT
    if (rank and u_py >= u_pny) or (not rank and u_pny >= u_py):
        assert between(c, pp, y)
    else:  # modes 1 and 2
        assert between(y, pp, c)


@settings(max_examples=400, deadline=None)
@given(utility, st.floats(0, 300), utility, zones, cpts, interactions)
def test_interactive_ordering_holds_when_braking_is_no_better_than_the_free_optimum(u_pass, below, u_yp, z, cpt,
                                                                                   inter):
    """u(xi_brake) <= u_pass and the validated weights (<= 0) give u_ny <= u_py, so continues <= P <= yields."""
    pred = predict_from_inputs(interactive_inputs(u_pass, u_pass - below, u_yp, z), cpt, inter)
    assert pred.u_pass_noyield[0] <= pred.u_pass_yield[0]
    assert between(pred.p_pass_if_ego_continues[0], pred.p_pass[0], pred.p_pass_if_ego_yields[0])


@settings(max_examples=300, deadline=None)
@given(utility, utility, utility, zones, cpts, interactions)
def test_interactive_prediction_is_always_between_the_conditionals(u_pass, u_brake, u_yp, z, cpt, inter):
    pred = predict_from_inputs(interactive_inputs(u_pass, u_brake, u_yp, z), cpt, inter)
    y, c, pp = pred.p_pass_if_ego_yields[0], pred.p_pass_if_ego_continues[0], pred.p_pass[0]
    if pred.u_pass_noyield[0] <= pred.u_pass_yield[0]:
        assert between(c, pp, y)
    else:  # mode 1: the brake branch of the max() is better than driving on freely
        assert between(y, pp, c)


@settings(max_examples=200, deadline=None)
@given(utility, utility, utility, prob, prob, rank_cpts.filter(lambda c: min(c.gamma, c.delta) >= 0.28))
def test_with_monotone_weights_p_pass_rises_with_the_belief_when_yielding_is_the_better_outcome(
        u_py, u_pny, u_y, p, q, cpt):
    if u_py < u_pny:
        u_py, u_pny = u_pny, u_py
    lo, hi = sorted((p, q))
    a = predict_from_inputs(paper_inputs(u_py, u_pny, u_y, lo), cpt).p_pass[0]
    b = predict_from_inputs(paper_inputs(u_py, u_pny, u_y, hi), cpt).p_pass[0]
    assert a <= b + TOL


# --- the modes where it need not hold, by name ---------------------------------------------------------------------


def test_mode_1_no_yield_outcome_better_reverses_the_order():
    paper = predict_from_inputs(paper_inputs(2.0, 10.0, 5.0, 0.4), CptParameters())
    assert paper.p_pass_if_ego_yields[0] < paper.p_pass[0] < paper.p_pass_if_ego_continues[0]
    # interactive: a braking path 5 better than the free optimum, nothing shared, no wait -> u_ny = u_py + 5
    z = (1.0, 1.0, 1.0, 1.0, 8.0, 1.0)
    inter = InteractionParameters(wait_weight=0.0, headway_s=0.0, wait_headway_s=-10.0)
    pred = predict_from_inputs(interactive_inputs(100.0, 105.0, 90.0, z), CptParameters(), inter)
    assert pred.u_pass_noyield[0] == pytest.approx(105.0)
    assert pred.p_pass_if_ego_yields[0] < pred.p_pass[0] < pred.p_pass_if_ego_continues[0]


def test_mode_2_the_printed_pairing_reverses_the_order():
    cpt = CptParameters(gamma=0.6, weighting=Weighting.PAPER_EQ12)
    pred = predict_from_inputs(paper_inputs(10.0, 2.0, 5.0, 0.4), cpt)
    assert pred.p_pass_if_ego_yields[0] < pred.p_pass[0] < pred.p_pass_if_ego_continues[0]
    assert pred.p_pass_if_ego_yields[0] == expit(2.0 - 5.0)  # v(u_pny) for a certain yield


def test_mode_3_weights_below_028_are_not_monotone_yet_stay_between():
    cpt = CptParameters(gamma=0.2)
    a, b = (predict_from_inputs(paper_inputs(10.0, 2.0, 5.0, p), cpt) for p in (0.001, 0.1))
    assert a.p_pass[0] > b.p_pass[0] + 1e-3  # a likelier yield, a smaller P(pass)
    for pred in (a, b):
        assert pred.p_pass_if_ego_continues[0] < pred.p_pass[0] < pred.p_pass_if_ego_yields[0]


def test_mode_4_non_finite_utilities_give_nan():
    pred = predict_from_inputs(paper_inputs(10.0, np.nan, 5.0, 0.4), CptParameters())
    assert np.isnan([pred.p_pass[0], pred.p_pass_if_ego_yields[0], pred.p_pass_if_ego_continues[0]]).all()
