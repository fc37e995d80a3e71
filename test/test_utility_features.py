"""Trajectory features and the linear utility (section IV-C, eq. linear_cost): numpy and casadi from one code."""

import casadi as ca
import numpy as np
import pytest

from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility.features import (
    HISTORY,
    feature_arguments,
    feature_sums,
    feature_values,
    kinematics,
    linear_utility,
    trajectory,
    utility,
)

MODEL = UtilityModel(theta=(1.0, 2.0, 0.5, -1.5), scales=(5.0, 2.0, 2.0, 10.0), v_traffic=8.0, dt=0.5)


def test_backward_differences_by_hand():
    # s_{-2}, s_{-1}, s_0 = 0, 0, 0 then s_1, s_2 = 1, 3 at dt = 0.5
    v, acc, jerk = kinematics(np.array([0.0, 0.0, 0.0, 1.0, 3.0]), 0.5)
    np.testing.assert_allclose(v, [2.0, 4.0])
    np.testing.assert_allclose(acc, [4.0, 4.0])  # (1 - 0 + 0)/0.25, (3 - 2 + 0)/0.25
    np.testing.assert_allclose(jerk, [8.0, 0.0])  # (1 - 0 + 0 - 0)/0.125, (3 - 3 + 0 - 0)/0.125
    # constant speed: no acceleration, no jerk
    v, acc, jerk = kinematics(np.arange(6.0), 1.0)
    np.testing.assert_allclose(v, 1.0)
    np.testing.assert_allclose(acc, 0.0)
    np.testing.assert_allclose(jerk, 0.0)


def test_feature_values_and_utility_by_hand():
    s = np.array([0.0, 0.0, 0.0, 1.0, 3.0])
    s_I = np.array([1.0, 13.0])
    speed, acc, jerk, prox = feature_values(s, MODEL, s_I)
    np.testing.assert_allclose(speed, np.exp([-(((2 - 8) / 5) ** 2), -(((4 - 8) / 5) ** 2)]))
    np.testing.assert_allclose(acc, np.exp([-4.0, -4.0]))
    np.testing.assert_allclose(jerk, np.exp([-16.0, 0.0]))
    np.testing.assert_allclose(prox, np.exp([0.0, -1.0]))  # bounded proximity penalty (docs/model.md, point 2)
    sums = feature_sums(s, MODEL, s_I)
    expected = np.array([speed.sum(), acc.sum(), jerk.sum(), prox.sum()])
    np.testing.assert_allclose(sums, expected)
    u = float(np.dot(MODEL.theta, expected))
    assert float(linear_utility(MODEL.theta, sums)) == pytest.approx(u)
    assert float(utility(s, MODEL, s_I)) == pytest.approx(u)


def test_absent_interacting_vehicle_has_no_proximity():
    s = np.array([0.0, 0.0, 0.0, 1.0, 3.0])
    assert feature_arguments(s, MODEL)[3] is None
    np.testing.assert_array_equal(feature_values(s, MODEL)[3], 0.0)
    assert feature_sums(s, MODEL)[3] == 0.0


def test_batched_inputs_and_feature_subsets():
    rng = np.random.default_rng(0)
    s = np.cumsum(rng.uniform(0.0, 1.0, (4, 7, 3 + 10)), axis=-1)
    s_I = rng.normal(size=(4, 7, 10))
    sums = feature_sums(s, MODEL, s_I)
    assert sums.shape == (4, 7, 4)
    np.testing.assert_allclose(sums[2, 3], feature_sums(s[2, 3], MODEL, s_I[2, 3]))
    sub = UtilityModel(features=("jerk", "speed"), theta=(1.0, 1.0), scales=(2.0, 5.0), v_traffic=8.0, dt=0.5)
    np.testing.assert_allclose(feature_sums(s, sub, s_I), sums[..., [2, 0]])
    # history broadcast against several futures
    np.testing.assert_array_equal(trajectory(np.zeros(3), np.ones((2, 5))).shape, (2, 8))


def test_numpy_and_casadi_are_the_same_code():
    rng = np.random.default_rng(1)
    n = 12
    x = ca.SX.sym("x", HISTORY + n)
    sI = ca.SX.sym("sI", n)
    th = ca.SX.sym("th", 4)
    f = ca.Function("u", [x, sI, th], [feature_sums(x, MODEL, sI), linear_utility(th, feature_sums(x, MODEL, sI))])
    for _ in range(5):
        s = np.cumsum(rng.uniform(0.0, 2.0, HISTORY + n))
        s_I = rng.uniform(-10, 10, n)
        theta = rng.normal(size=4)
        sums_ca, u_ca = f(s, s_I, theta)
        np.testing.assert_allclose(np.asarray(sums_ca).ravel(), feature_sums(s, MODEL, s_I), rtol=1e-13, atol=1e-13)
        assert float(u_ca) == pytest.approx(float(linear_utility(theta, feature_sums(s, MODEL, s_I))), rel=1e-13)
    # MX graphs too
    xm = ca.MX.sym("x", HISTORY + n)
    fm = ca.Function("u", [xm], [feature_sums(xm, MODEL)])
    s = np.cumsum(rng.uniform(0.0, 2.0, HISTORY + n))
    np.testing.assert_allclose(np.asarray(fm(s)).ravel(), feature_sums(s, MODEL), rtol=1e-13)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="3 history positions"):
        kinematics(np.zeros(3), 0.1)
    bad = UtilityModel(features=("speed", "comfort"), theta=(1.0, 1.0), scales=(1.0, 1.0))
    with pytest.raises(ValueError, match="unknown feature 'comfort'"):
        feature_arguments(np.zeros(6), bad)
