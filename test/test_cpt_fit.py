"""Recovery of CPT parameters by the logistic fit on inputs with known labels."""

import numpy as np
import pytest

from cpt_predictor.model.decision import CptParameters
from cpt_predictor.pair.cpt_fit import FULL_FREE, fit_cpt, mean_log_loss
from cpt_predictor.pair.pair_model import PairInputs, predict_from_inputs


def synthetic_inputs(n, seed=0):
    rng = np.random.default_rng(seed)
    u_py = rng.uniform(5, 25, n)
    u_pny = u_py - rng.uniform(0, 15, n)
    u_y = rng.uniform(5, 20, n)
    ttc_T = rng.uniform(0.5, 8, n)
    ttc_I = rng.uniform(0.5, 8, n)
    p_iy = 1 / (1 + np.exp(ttc_T - ttc_I))
    z = np.zeros(n)
    return PairInputs(u_py, np.maximum(u_pny, 0.1), u_y, ttc_T, ttc_I, p_iy, z - 10, z - 20)


def sample_labels(inputs, params, seed=1):
    p = predict_from_inputs(inputs, params).p_pass
    return np.random.default_rng(seed).uniform(size=p.shape) < p


def test_recovers_alpha_gamma():
    truth = CptParameters(alpha=0.8, gamma=0.6)
    inputs = synthetic_inputs(20000)
    y = sample_labels(inputs, truth)
    fit = fit_cpt(inputs, y)
    assert fit.converged
    # Tolerance: refitting on 5 other seeds gave alpha 0.791-0.802, gamma 0.597-0.609 (sd ~0.005);
    # 0.05 is ten standard deviations, so a failure means a broken fit, not bad luck.
    assert fit.params.alpha == pytest.approx(0.8, abs=0.05)
    assert fit.params.gamma == pytest.approx(0.6, abs=0.05)
    assert fit.loss <= mean_log_loss(inputs, y, truth) + 1e-9
    # The fixed parameters stay at the paper's values.
    assert (fit.params.beta, fit.params.lam, fit.params.u0, fit.params.temperature) == (1.0, 1.0, 0.0, 1.0)


def test_full_fit_is_at_least_as_good_and_within_bounds():
    truth = CptParameters(alpha=0.7, gamma=0.5, temperature=2.0)
    inputs = synthetic_inputs(5000, seed=3)
    y = sample_labels(inputs, truth, seed=4)
    paper = fit_cpt(inputs, y)
    full = fit_cpt(inputs, y, free=FULL_FREE)
    assert full.loss <= paper.loss + 1e-6
    p = full.params
    assert 0 < p.alpha <= 1 and 0 < p.beta <= 1 and p.lam >= 1 and 0.28 <= p.gamma <= 1 and p.temperature > 0


def test_no_free_parameters_reports_the_loss_of_base():
    inputs = synthetic_inputs(100)
    y = np.arange(100) % 2 == 0
    fit = fit_cpt(inputs, y, free=())
    assert fit.params == CptParameters()
    assert fit.loss == pytest.approx(mean_log_loss(inputs, y, CptParameters()))


def test_rejects_bad_calls():
    inputs = synthetic_inputs(10)
    with pytest.raises(ValueError, match="9 labels for 10 frames"):
        fit_cpt(inputs, np.ones(9, bool))
    with pytest.raises(ValueError, match="unknown CPT parameter 'rho'"):
        fit_cpt(inputs, np.ones(10, bool), free=("rho",))
