"""The mode forecast's driver model (IDM from the present state) and its fit, on synthetic states."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cpt_predictor.forecast.driver_model import clear_time, driver_positions, integration_step, mode_positions
from cpt_predictor.forecast.fit import ModeFitData, cross_validated_modes, file_folds, fit_modes, mode_loss
from cpt_predictor.formats.modes import ModeOutput
from cpt_predictor.model.mode_parameters import DEFAULT_MODES, DriverParameters, ModeParameters

FREE = DriverParameters(desired_speed=8.0, max_accel=1.5, relax_time_s=1.0)
YIELD = DriverParameters(desired_speed=6.0, max_accel=1.5, relax_time_s=0.5, comfort_decel=1.5, time_headway_s=1.0,
                         jam_gap_m=2.0)


def test_a_mode_starts_as_constant_acceleration_and_reaches_its_desired_speed():
    s0, v0, a0 = np.array([-30.0, -30.0]), np.array([3.0, 10.0]), np.array([0.8, -1.0])
    s = driver_positions(s0, v0, a0, FREE, 8.0, 0.1, 400)
    np.testing.assert_allclose(s[:, 0], s0 + v0 * 0.1 + 0.5 * a0 * 0.01, atol=1e-12)  # a(0) = a_now
    ca = s0[:, None] + v0[:, None] * 0.5 + 0.5 * a0[:, None] * 0.25
    assert np.all(np.abs(s[:, 4] - ca[:, 0]) < 0.05)  # still constant acceleration's within 5 cm at 0.5 s
    v_end = (s[:, -1] - s[:, -2]) / 0.1
    np.testing.assert_allclose(v_end, 8.0, atol=0.05)  # the free road's equilibrium v = v_0
    assert np.all(np.diff(s, axis=1) >= 0.0)


def test_the_yield_mode_stops_before_its_obstacle_and_sets_off_when_released():
    s0, v0, a0 = np.full(3, -25.0), np.full(3, 6.0), np.zeros(3)
    release = np.array([np.inf, 4.0, 4.0])
    obstacle = np.array([0.0, 0.0, -30.0])  # the last one is behind T: it does not hold it
    s = driver_positions(s0, v0, a0, YIELD, 8.0, 0.1, 150, obstacle_s=obstacle, release_s=release)
    assert np.all(np.diff(s, axis=1) >= -1e-12)  # never reverses
    assert s[0].max() < 0.0 and s[0, -1] > -YIELD.jam_gap_m - 0.5  # waits just short of it for good
    assert np.all(s[1, :40] < 0.0) and s[1, -1] > 20.0  # held until 4 s, then drives on
    np.testing.assert_allclose(s[2], driver_positions(s0[:1], v0[:1], a0[:1], YIELD, 8.0, 0.1, 150)[0])


def test_any_step_samples_the_same_roll_out():
    args = (np.array([-20.0]), np.array([4.0]), np.array([0.5]), np.array([3.0]), DEFAULT_MODES)
    fine = mode_positions(*args, 0.1, 150)
    coarse = mode_positions(*args, 0.5, 30)
    for a, b in zip(fine, coarse, strict=True):
        np.testing.assert_allclose(b, a[:, 4::5], atol=1e-9)
    assert integration_step(0.25) == pytest.approx((0.25 / 3, 3))
    nan = mode_positions(np.array([np.nan]), np.array([4.0]), np.array([0.0]), np.array([1.0]), DEFAULT_MODES, 0.5, 4)
    assert np.isnan(nan[0]).all() and np.isnan(nan[1]).all()


def test_clear_time_and_mode_output():
    np.testing.assert_allclose(clear_time([-27.0, 5.0, -10.0], [10.0, 3.0, 0.0]), [3.0, 0.0, np.inf])
    assert ModeOutput().steps == 30 and ModeOutput(3.0, 0.1).steps == 30
    for bad in ((0.0, 0.5), (31.0, 0.5), (15.0, 0.0), (15.0, 0.7), (3.0, 4.0)):
        with pytest.raises(ValueError, match="mode"):
            ModeOutput(*bad)


def _synthetic(n: int, seed: int) -> tuple[ModeFitData, ModeParameters]:
    """Frames whose futures are the shipped drivers' own roll-outs plus noise, half of them yielding."""
    rng = np.random.default_rng(seed)
    s0 = rng.uniform(-30.0, -8.0, n)
    v0 = rng.uniform(0.5, 7.0, n)
    a0 = rng.normal(0.0, 0.5, n)
    t_clear = rng.uniform(0.5, 4.0, n)
    label = np.arange(n) % 2 == 0
    truth = dataclasses.replace(DEFAULT_MODES, pass_driver=dataclasses.replace(DEFAULT_MODES.pass_driver,
                                                                               desired_speed=6.0))
    s_pass, s_yield = mode_positions(s0, v0, a0, t_clear, truth, 0.1, 30)
    future = np.where(label[:, None], s_pass, s_yield) + rng.normal(0.0, 0.02, (n, 30))
    future[::7, 25:] = np.nan  # some futures end early: left out of the fit
    group = np.array([f"file_{(i // 2) % 4}.csv" for i in range(n)])
    return ModeFitData(s0, v0, a0, t_clear, label, future, 0.1, group), truth


def test_the_fit_recovers_the_drivers_that_made_the_data():
    data, truth = _synthetic(400, 0)
    start = dataclasses.replace(DEFAULT_MODES, pass_driver=dataclasses.replace(DEFAULT_MODES.pass_driver,
                                                                               desired_speed=10.0))
    fitted, info = fit_modes(data, start=start, maxiter=4)
    assert fitted.pass_driver.desired_speed == pytest.approx(6.0, abs=0.3)
    assert info["frames_pass"] == sum(1 for i in range(0, 400, 2) if i % 7)  # the ones observed to 3 s
    seen = np.isfinite(data.future).all(axis=1) & data.label_pass
    before = mode_positions(data.s0, data.v0, data.a0, data.t_clear, start, 0.1, 30)[0]
    after = mode_positions(data.s0, data.v0, data.a0, data.t_clear, fitted, 0.1, 30)[0]
    assert mode_loss(after[seen], data.future[seen]) < 0.2 * mode_loss(before[seen], data.future[seen])


def test_cross_validation_holds_each_file_out_of_its_own_fit():
    data, _ = _synthetic(240, 1)
    fold = file_folds(data.group, 2)
    assert set(fold[data.group == "file_0.csv"]) == {0} and set(fold[data.group == "file_1.csv"]) == {1}
    seen_folds = []
    s_pass, s_yield, fitted = cross_validated_modes(data, 0.5, 6, folds=2, maxiter=1,
                                                    on_fold=lambda i, p: seen_folds.append(i))
    assert seen_folds == [0, 1] and len(fitted) == 2 and s_pass.shape == (240, 6)
    rows = np.flatnonzero(fold == 1)
    expect = mode_positions(data.s0[rows], data.v0[rows], data.a0[rows], data.t_clear[rows], fitted[1], 0.5, 6)
    np.testing.assert_allclose(s_yield[rows], expect[1])
    with pytest.raises(ValueError, match="at least 2 recording files"):
        file_folds(np.array(["a.csv"] * 3), 5)


def test_the_warm_up_compiles_every_kind_of_call_the_node_makes():
    """One pair and several (a scalar obstacle/release is a read-only view for one, a copy for several): after the
    warm-up no frame compiles (a compile cost the node's first frame of pairs ~30-170 ms: a backlog at every start)."""
    from cpt_predictor.forecast.driver_model import _roll_out, mode_positions, warm_up
    from cpt_predictor.model.mode_parameters import DEFAULT_MODES

    warm_up()
    kinds = len(_roll_out.signatures)
    for n in (1, 2, 7):
        mode_positions(np.full(n, -30.0), np.full(n, 6.0), np.zeros(n), np.full(n, 1.5), DEFAULT_MODES, 0.5, 30)
    assert len(_roll_out.signatures) == kinds
