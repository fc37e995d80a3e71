"""The shared window -> inputs -> prediction chain."""

from dataclasses import fields

import numpy as np
import pytest

from cpt_predictor.model.decision import belief_interacting_yields
from cpt_predictor.model.model_file import load_model
from cpt_predictor.pair.pair_model import (
    PairPrediction,
    PairWindows,
    explain,
    pair_inputs,
    positions_from_speed,
    predict_windows,
)

MODEL = load_model("config/cpt_params.yaml")
PAPER = load_model("config/cpt_params_paper.yaml")


def windows(n=12, seed=0):
    rng = np.random.default_rng(seed)
    vT = rng.uniform(2, 10, (n, 1)) + rng.normal(0, 0.2, (n, 10)).cumsum(axis=1) * 0.1
    vI = rng.uniform(3, 10, (n, 1)) * np.ones((1, 10))
    sT = -rng.uniform(5, 35, (n, 1)) + np.cumsum(vT * 0.1, axis=1) - vT[:, :1] * 1.0
    sI = -rng.uniform(10, 55, (n, 1)) + np.cumsum(vI * 0.1, axis=1) - vI[:, :1] * 1.0
    stop = np.where(rng.uniform(size=n) < 0.5, -2.0, np.nan)
    return PairWindows(sT, np.abs(vT), sI, vI, stop)


def test_positions_from_speed_is_exact_for_constant_speed_and_keeps_the_present():
    s = np.array([[-20.0, -19.0, -18.0, -17.0]])
    v = np.full((1, 4), 10.0)
    np.testing.assert_allclose(positions_from_speed(s + np.array([0.03, -0.02, 0.01, 0.0]), v, 0.1), s)
    # Speeds ramping 0..3 m/s: trapezoid steps 0.05, 0.15, 0.25 back from the present position.
    out = positions_from_speed(np.zeros((1, 4)), np.array([[0.0, 1.0, 2.0, 3.0]]), 0.1)
    np.testing.assert_allclose(out, [[-0.45, -0.4, -0.25, 0.0]])


def test_predictions_do_not_depend_on_the_batch():
    w = windows()
    batch = predict_windows(w, MODEL)
    for i in (0, 5, 11):
        one = predict_windows(w.subset([i]), MODEL)
        assert one.p_pass[0] == pytest.approx(batch.p_pass[i], abs=1e-12)
        assert one.v_pass[0] == pytest.approx(batch.v_pass[i], abs=1e-9)


def test_prediction_fields_are_consistent():
    w = windows()
    p = predict_windows(w, MODEL)
    assert len(p) == 12
    assert np.all((p.p_pass >= 0) & (p.p_pass <= 1))
    np.testing.assert_allclose(p.p_pass + p.p_yield, 1.0)
    np.testing.assert_allclose(p.s_target, w.s_T[:, -1])
    inputs = pair_inputs(w, MODEL.utility)
    i = MODEL.interaction
    belief = belief_interacting_yields(inputs.t_target, inputs.t_interacting, inputs.bound_s - inputs.s_target,
                                       inputs.v_target,
                                       -inputs.s_interacting, inputs.v_interacting, i)
    np.testing.assert_allclose(belief, p.p_interacting_yields)
    paper = predict_windows(w, PAPER)
    np.testing.assert_allclose(pair_inputs(w, PAPER.utility).p_interacting_yields, paper.p_interacting_yields)
    assert np.all(np.isnan(pair_inputs(w, PAPER.utility).t_brake_in))  # the paper's inputs leave them out
    text = explain(p.row(0), 12, 7)
    assert "Vehicle 12" in text and "P(pass) = " in text


def _assert_same(a, b):
    assert type(a) is type(b)
    for f in fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


def test_windows_subset_and_concat():
    w = windows()
    mask = np.isnan(w.stop_line_s)
    assert 0 < mask.sum() < len(w)
    parts = [w.subset(slice(0, 5)), w.subset(np.arange(5, 12))]
    assert [len(p) for p in parts] == [5, 7]
    _assert_same(PairWindows.concat(parts), w)
    sub = w.subset(mask)
    np.testing.assert_array_equal(sub.s_T, w.s_T[mask])
    np.testing.assert_array_equal(sub.stop_line_s, w.stop_line_s[mask])
    one = w.subset([3])
    assert one.s_T.shape == (1, w.s_T.shape[1]) and one.stop_line_s.shape == (1,)
    _assert_same(PairWindows.concat([w.subset([3]), w.subset([0])]), w.subset([3, 0]))


def test_prediction_subset_and_concat():
    w = windows()
    p = predict_windows(w, MODEL)
    parts = [p.subset(slice(0, 4)), p.subset(np.arange(4, 12))]
    assert [len(q) for q in parts] == [4, 8]
    _assert_same(PairPrediction.concat(parts), p)
    order = np.array([7, 2, 2, 11])
    sub = p.subset(order)
    assert len(sub) == 4
    assert [sub.row(j) for j in range(4)] == [p.row(i) for i in order]
    mask = p.p_pass >= 0.5
    _assert_same(p.subset(mask), p.subset(np.flatnonzero(mask)))
    # the prediction of a subset of windows is that subset of the prediction (the batch does not matter)
    again = predict_windows(w.subset(order), MODEL)
    for f in fields(sub):
        np.testing.assert_allclose(getattr(again, f.name), getattr(sub, f.name), rtol=1e-12, err_msg=f.name)


def test_window_shape_errors():
    with pytest.raises(ValueError, match="v_T has shape"):
        PairWindows(np.zeros((2, 10)), np.zeros((2, 9)), np.zeros((2, 10)), np.zeros((2, 10)), np.nan)
    with pytest.raises(ValueError, match="at least 3 samples"):
        PairWindows(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)), np.nan)


@pytest.mark.parametrize("x", [0.5, 0.25, 1.0, 0.0, 9.359197306046951e-09, 1e-10, -8.52825517354588, -3.0,
                               0.9999999906408027, 123.0, 1e22, 5e-324])
def test_csv_floats_are_exact_with_six_decimals(x):
    from cpt_predictor.online.offline import format_float

    s = format_float(x)
    assert float(s) == x
    assert len(s.split(".")[-1]) >= 6


@pytest.mark.parametrize("kind", ["interactive", "paper"])
def test_the_warm_up_predicts_one_pair_with_its_modes(kind):
    from cpt_predictor.model.model_file import default_model_path, load_model, paper_model_path
    from cpt_predictor.pair.pair_model import warm_up_prediction

    model = load_model(default_model_path() if kind == "interactive" else paper_model_path())
    pred = warm_up_prediction(model)
    assert 0.0 <= float(pred.p_pass[0]) <= 1.0 and pred.s_pass.shape == (1, model.utility.horizon)
