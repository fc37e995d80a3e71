"""The pair's two modes: T's passing and yielding trajectories kept from the solve (s_pass / s_yield)."""

import numpy as np
import pytest

from cpt_predictor.formats.prediction_rows import PairKey, prediction_rows
from cpt_predictor.model.model_file import load_model
from cpt_predictor.pair.pair_model import (
    MODE_FIELDS,
    PairInputs,
    PairPrediction,
    PairWindows,
    mode_dt,
    mode_times,
    pair_inputs,
    positions_from_speed,
    predict_windows,
)
from cpt_predictor.utility.outcomes import pair_outcomes
from cpt_predictor.utility.trajectories import pair_utilities

MODELS = {"interactive": load_model("config/cpt_params.yaml"), "paper": load_model("config/cpt_params_paper.yaml")}


def windows(n=6, seed=3):
    rng = np.random.default_rng(seed)
    vT = rng.uniform(3, 9, (n, 1)) * np.ones((1, 10))
    vI = rng.uniform(4, 9, (n, 1)) * np.ones((1, 10))
    sT = -rng.uniform(8, 30, (n, 1)) + (np.arange(10) - 9) * 0.1 * vT
    sI = -rng.uniform(10, 40, (n, 1)) + (np.arange(10) - 9) * 0.1 * vI
    return PairWindows(sT, vT, sI, vI, np.where(np.arange(n) % 2 == 0, -2.0, np.nan))


@pytest.mark.parametrize("kind", ["interactive", "paper"])
def test_modes_are_the_solved_trajectories_of_the_outcomes(kind):
    model = MODELS[kind]
    assert model.utility.outcomes == kind
    w = windows()
    p = predict_windows(w, model)
    n = model.utility.horizon
    assert p.s_pass.shape == p.s_yield.shape == (len(w), n)
    assert np.isfinite(p.s_pass).all() and np.isfinite(p.s_yield).all()
    assert mode_dt(model) == mode_dt(model.utility) == model.utility.dt
    np.testing.assert_allclose(mode_times(model), np.arange(1, n + 1) * model.utility.dt)
    hist = positions_from_speed(w.s_T, w.v_T, model.utility.dt)
    if kind == "paper":
        u = pair_utilities(hist, w.s_I[:, -1], w.v_I[:, -1], w.stop_line_s, model.utility, return_trajectories=True)
        np.testing.assert_array_equal(p.s_pass, u.pass_trajectory)
        np.testing.assert_array_equal(p.s_yield, u.yield_trajectory)
        # the paper's yield stays behind its bound over the whole horizon
        assert (p.s_yield <= u.yield_bound[:, None] + 1e-6).all()
    else:
        o = pair_outcomes(hist, w.s_I[:, -1], w.v_I[:, -1], w.stop_line_s, model.utility)
        np.testing.assert_array_equal(p.s_pass, o.pass_trajectory)
        np.testing.assert_array_equal(p.s_yield, o.yield_trajectory)
    # same frame as s_target: the first step is one dt of driving from the present position
    v = w.v_T[:, -1]
    assert np.all(np.abs(p.s_pass[:, 0] - (p.s_target + v * model.utility.dt)) < 0.5)
    assert np.all(p.s_yield <= p.s_pass + 1e-6)  # yielding never gets further than passing


def test_modes_leave_the_rows_and_the_other_numbers_alone():
    model = MODELS["interactive"]
    w = windows()
    p = predict_windows(w, model)
    assert not set(MODE_FIELDS) & set(p.row(0))
    keys = [PairKey("z", str(i), "9", 100) for i in range(len(w))]
    assert all(not set(MODE_FIELDS) & set(r) for r in prediction_rows(keys, p))
    # a prediction built without modes has (P, 0) of them; its values are the same
    inputs = pair_inputs(w, model.utility)
    stripped = PairInputs(**{**{k: getattr(inputs, k) for k in inputs.__dataclass_fields__},
                             "s_pass": None, "s_yield": None})
    from cpt_predictor.pair.pair_model import predict_from_inputs

    q = predict_from_inputs(stripped, model.cpt, model.interaction)
    assert q.s_pass.shape == (len(w), 0)
    assert [q.row(i) for i in range(len(w))] == [p.row(i) for i in range(len(w))]


def test_subset_and_concat_carry_the_modes_along_the_first_axis():
    p = predict_windows(windows(), MODELS["interactive"])
    order = np.array([4, 1, 1])
    sub = p.subset(order)
    np.testing.assert_array_equal(sub.s_pass, p.s_pass[order])
    np.testing.assert_array_equal(sub.s_yield, p.s_yield[order])
    both = PairPrediction.concat([p.subset(slice(0, 2)), p.subset(slice(2, None))])
    np.testing.assert_array_equal(both.s_pass, p.s_pass)
    np.testing.assert_array_equal(both.s_yield, p.s_yield)
    # the modes of a pair do not depend on its batch
    one = predict_windows(windows().subset([4]), MODELS["interactive"])
    np.testing.assert_allclose(one.s_pass[0], p.s_pass[4], rtol=0, atol=1e-9)
    np.testing.assert_allclose(one.s_yield[0], p.s_yield[4], rtol=0, atol=1e-9)
