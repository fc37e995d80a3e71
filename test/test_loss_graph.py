"""The interactive model's loss graph (casadi) equals the numpy model and its gradient is exact."""

from dataclasses import replace

import numpy as np
import pytest

from cpt_predictor.model.decision import CptParameters, InteractionParameters
from cpt_predictor.pair.cpt_fit import fit_interactive, mean_log_loss
from cpt_predictor.pair.loss_graph import interactive_loss
from cpt_predictor.pair.pair_model import PairInputs

FREE = ("alpha", "beta", "gamma", "delta", "u0", "temperature", "asc_yield", "lapse", "wait_weight",
        "occupancy_weight", "headway_s", "wait_headway_s", "belief_intercept", "belief_gap", "belief_d_target",
        "belief_a_interacting", "noise_stakes", "inertia", "yield_ttc")


def synthetic_inputs(n=400, seed=1):
    """Interactive-model inputs of ``n`` plausible pair-frames (utilities, zone times, speeds, accelerations)."""
    rng = np.random.default_rng(seed)
    u_pass = rng.uniform(100, 160, n)
    t_in = rng.uniform(0, 4, n)
    i_in = rng.uniform(0, 5, n)
    col = {
        "u_pass_yield": u_pass, "u_pass_noyield": u_pass - rng.uniform(0, 40, n),
        "u_yield": u_pass - rng.uniform(0, 60, n), "ttc_target": t_in + 1, "ttc_interacting": i_in + 1,
        "p_interacting_yields": rng.uniform(0, 1, n), "s_target": rng.uniform(-30, -1, n),
        "s_interacting": rng.uniform(-50, -1, n), "v_target": rng.uniform(0, 10, n),
        "v_interacting": rng.uniform(0, 10, n), "t_target": t_in + 1, "t_interacting": i_in + 1,
        "t_target_in": t_in, "t_target_out": np.minimum(t_in + 2, 10), "t_brake_in": t_in,
        "t_brake_out": np.where(rng.random(n) < 0.5, 10.0, t_in + 3), "t_interacting_in": i_in,
        "t_interacting_out": np.minimum(i_in + 1.5, 10), "lookahead_s": np.full(n, 10.0), "bound_s": np.full(n, -5.0),
        "a_interacting": rng.normal(0, 1, n), "a_target": rng.normal(0, 1, n),
        "t_target_conflict_in": np.minimum(t_in + 0.7, 10), "t_brake_conflict_in": np.minimum(t_in + 0.9, 10),
    }
    return PairInputs(**col), rng.random(n) < 0.4


CPT = CptParameters(alpha=0.8, beta=0.9, gamma=0.7, delta=0.8, u0=-3.0, temperature=15.0, asc_yield=40.0, lapse=0.02)
INTER = InteractionParameters(wait_weight=-10.0, occupancy_weight=-30.0, headway_s=3.0, wait_headway_s=2.0,
                              belief_intercept=-0.5, belief_gap=0.4, belief_d_target=-1.0, belief_a_interacting=-0.3,
                              noise_stakes=0.05, inertia=8.0, yield_ttc=2.0, yield_ttc_cap_s=3.0)


@pytest.mark.parametrize("zone", ["line", "conflict"])
def test_graph_equals_the_numpy_model_and_its_gradient_is_exact(zone):
    inputs, y = synthetic_inputs()
    inter = replace(INTER, target_zone=zone)
    f = interactive_loss(inputs, y, FREE, CPT, inter)
    x0 = np.array([getattr(CPT if hasattr(CPT, k) else inter, k) for k in FREE], dtype=float)
    loss, grad = f(x0)
    assert loss == pytest.approx(mean_log_loss(inputs, y, CPT, inter), rel=1e-9)
    eps = 1e-6
    for i in range(len(FREE)):
        e = np.zeros_like(x0)
        e[i] = eps * max(1.0, abs(x0[i]))
        fd = (f(x0 + e)[0] - f(x0 - e)[0]) / (2 * e[i])
        assert grad[i] == pytest.approx(fd, rel=1e-4, abs=1e-7), FREE[i]


def test_the_fit_recovers_a_model_it_generated():
    inputs, _ = synthetic_inputs(n=3000, seed=2)
    truth_cpt = CptParameters(temperature=10.0, asc_yield=20.0)
    truth = InteractionParameters(wait_weight=-5.0, occupancy_weight=-20.0, headway_s=2.0, wait_headway_s=1.0,
                                  belief_intercept=0.3, belief_gap=0.5, inertia=15.0)
    from cpt_predictor.pair.pair_model import predict_from_inputs

    p = predict_from_inputs(inputs, truth_cpt, truth).p_pass
    y = np.random.default_rng(3).random(len(p)) < p
    stages = (("wait_weight", "occupancy_weight", "headway_s", "wait_headway_s", "belief_intercept", "belief_gap",
               "asc_yield", "temperature", "inertia"),)
    fit = fit_interactive(inputs, y, stages=stages, start_belief=False, belief_prior_sd=None, scale_prior_sd=None)
    assert fit.loss <= mean_log_loss(inputs, y, truth_cpt, truth) + 2e-3  # a local optimum as good as the truth
    assert fit.interaction.inertia > 0
