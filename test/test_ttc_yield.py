"""The TTC yield constant: V(a_y) + yield_ttc min(TTC_T, cap) (issue 19), its default and its post-fit slope."""

from dataclasses import replace

import numpy as np
import pytest
from test_loss_graph import CPT, INTER, synthetic_inputs

from cpt_predictor.model.decision import InteractionParameters, ttc_yield_constant
from cpt_predictor.pair.cpt_fit import fit_ttc_yield_slope
from cpt_predictor.pair.pair_model import predict_from_inputs


def test_the_constant_grows_with_the_targets_ttc_up_to_the_cap():
    params = InteractionParameters(yield_ttc=2.0, yield_ttc_cap_s=10.0)
    ttc = np.array([0.0, 1.5, 10.0, 25.0, 60.0])  # at the point, moving, at the cap, beyond it, standing
    assert np.array_equal(ttc_yield_constant(ttc, params), [0.0, 3.0, 20.0, 20.0, 20.0])
    assert ttc_yield_constant(ttc, InteractionParameters()) == 0.0
    with pytest.raises(ValueError, match="yield_ttc_cap_s"):
        InteractionParameters(yield_ttc_cap_s=0.0)


def test_it_shifts_the_decisions_logit_by_itself_over_the_temperature_and_nothing_else():
    inputs, _ = synthetic_inputs()
    cpt = replace(CPT, lapse=0.0)
    inter = replace(INTER, noise_stakes=0.0, yield_ttc=0.0)
    base = predict_from_inputs(inputs, cpt, inter)
    with_term = predict_from_inputs(inputs, cpt, replace(inter, yield_ttc=3.0, yield_ttc_cap_s=4.0))
    shift = 3.0 * np.minimum(inputs.ttc_target, 4.0)
    assert np.allclose(with_term.v_yield, base.v_yield + shift, rtol=0, atol=1e-9)
    assert np.array_equal(with_term.v_pass, base.v_pass)
    logit = lambda p: np.log(p) - np.log1p(-p)  # noqa: E731
    assert np.allclose(logit(with_term.p_pass), logit(base.p_pass) - shift / cpt.temperature, atol=1e-7)
    # the conditionals compare V(a_p | p_Iy = 1 or 0) with the same V(a_y): the term lowers both
    assert np.all(with_term.p_pass_if_ego_yields <= base.p_pass_if_ego_yields)


def test_the_default_leaves_every_number_as_it_was():
    inputs, _ = synthetic_inputs()
    a = predict_from_inputs(inputs, CPT, replace(INTER, yield_ttc=0.0))
    b = predict_from_inputs(inputs, CPT, replace(INTER, yield_ttc=0.0, yield_ttc_cap_s=3.0))
    for name in ("p_pass", "v_pass", "v_yield", "p_pass_if_ego_yields", "p_pass_if_ego_continues"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name


def test_the_post_fit_recovers_the_slope_it_was_generated_with():
    rng = np.random.default_rng(4)
    n = 20000
    margin = rng.normal(0.0, 2.5, n)
    ttc = np.where(rng.random(n) < 0.3, 60.0, rng.uniform(0.0, 12.0, n))
    truth = 0.08
    z = margin - truth * np.minimum(ttc, 10.0)
    p = 0.01 + 0.98 / (1.0 + np.exp(-z))
    y = rng.random(n) < p
    b = fit_ttc_yield_slope(margin, ttc, y, lapse=0.02, cap_s=10.0)
    assert b == pytest.approx(truth, abs=0.02)
    assert fit_ttc_yield_slope(z, ttc, y, lapse=0.02, cap_s=10.0) == pytest.approx(0.0, abs=0.02)
    with pytest.raises(ValueError, match="one shape"):
        fit_ttc_yield_slope(margin, ttc[:-1], y)
