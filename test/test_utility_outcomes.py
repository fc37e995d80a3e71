"""The interactive model's outcome trajectories and zone times (cpt_predictor.utility.outcomes)."""

from dataclasses import replace

import numpy as np
import pytest

from cpt_predictor.model.decision import (
    InteractionParameters,
    interactive_outcome_utilities,
    shared_zone_time,
    waiting_time,
)
from cpt_predictor.model.model_file import UtilityModel
from cpt_predictor.utility.outcomes import commit_then_brake, constant_speed_times, crossing_times, pair_outcomes
from cpt_predictor.utility.trajectories import pair_utilities

MODEL = UtilityModel(features=("speed", "acceleration", "jerk", "proximity"), theta=(1.8, 3.5, 0.04, 0.0),
                     outcomes="interactive", reaction_time_s=1.0, lookahead_s=10.0)


def hist(s0, v0, dt=0.1):
    return np.array([[s0 - 2 * v0 * dt, s0 - v0 * dt, s0]])


def test_crossing_times_interpolate_and_cap():
    x = np.array([[1.0, 2.0, 3.0, 4.0]])
    assert crossing_times(np.array([0.0]), x, 2.5, 0.1)[0] == pytest.approx(0.25)
    assert crossing_times(np.array([0.0]), x, 9.0, 0.1)[0] == pytest.approx(0.4)  # never: the lookahead
    assert crossing_times(np.array([5.0]), x, 2.0, 0.1)[0] == 0.0  # already past


def test_constant_speed_times():
    t = constant_speed_times(np.array([-30.0, -30.0, 5.0]), np.array([10.0, 0.0, 3.0]), 0.0, 10.0)
    np.testing.assert_allclose(t, [3.0, 10.0, 0.0])


def test_commit_then_brake_follows_the_pass_then_stops():
    dt = 0.1
    x = -20.0 + 8.0 * dt * np.arange(1, 101)[None, :]
    b = commit_then_brake(x, np.array([[-20.8, -20.0]]), 10, dt, 6.0)
    np.testing.assert_allclose(b[0, :10], x[0, :10])
    v = np.diff(b[0]) / dt
    assert v[-1] == pytest.approx(0.0) and np.all(np.diff(v[10:]) <= 1e-9)
    assert b[0, -1] == pytest.approx(x[0, 9] + 8.0**2 / (2 * 6.0), abs=0.5)


def test_braking_without_reaction_time_starts_from_the_present_speed():
    dt = 0.1
    x = -20.0 + 8.0 * dt * np.arange(1, 101)[None, :]
    b = commit_then_brake(x, np.array([[-20.8, -20.0]]), 0, dt, 6.0)  # 8 m/s now
    v = np.diff(np.concatenate([[-20.0], b[0]])) / dt
    assert v[0] == pytest.approx(8.0 - 6.0 * dt)
    assert b[0, -1] == pytest.approx(-20.0 + 8.0**2 / (2 * 6.0), abs=0.5)


def test_yield_is_held_only_until_the_interacting_vehicle_has_cleared():
    h = hist(-15.0, 6.0)
    held = pair_utilities(h, np.array([-10.0]), np.array([8.0]), np.array([-5.0]), MODEL, return_trajectories=True,
                          yield_until_s=np.array([1.0]))
    always = pair_utilities(h, np.array([-10.0]), np.array([8.0]), np.array([-5.0]), MODEL, return_trajectories=True)
    steps = np.arange(1, MODEL.horizon + 1) * MODEL.dt
    assert np.all(held.yield_trajectory[0, steps < 1.0] <= -5.0 + 1e-9)
    assert held.yield_trajectory[0, -1] > -5.0  # free afterwards: it goes on
    assert np.all(always.yield_trajectory[0] <= -5.0 + 1e-9)
    assert held.u_yield[0] > always.u_yield[0]  # a short wait costs less than a stop


def test_waiting_grows_with_the_time_the_interacting_vehicle_needs():
    o = pair_outcomes(np.repeat(hist(-12.0, 4.0), 3, axis=0), np.array([-8.0, -30.0, -55.0]), np.array([8.0] * 3),
                      np.array([-4.0] * 3), MODEL)
    assert np.all(np.diff(o.t_interacting_out) > 0)
    zones = o.zone_times()
    wait = waiting_time(zones, 0.0)
    assert np.all(np.diff(wait) >= 0) and wait[2] > wait[0] + 2.0
    assert np.all(wait >= 0) and np.all(wait <= o.lookahead_s)
    assert np.all(o.t_target_in <= o.t_target + 1e-9) and np.all(o.t_target <= o.t_target_out + 1e-9)


def test_a_target_far_ahead_of_the_interacting_vehicle_shares_nothing_when_it_carries_on():
    # T 5 m before the conflict point at 8 m/s, I 55 m away at 6 m/s: T clears ~1 s, I arrives ~9 s.
    o = pair_outcomes(hist(-5.0, 8.0), np.array([-55.0]), np.array([6.0]), np.array([np.nan]), MODEL)
    zones = o.zone_times()
    assert shared_zone_time(zones.target_in, zones.target_out, zones, 1.0)[0] == 0.0
    u = interactive_outcome_utilities(o.u_pass, o.u_yield_path, o.u_brake_path, zones,
                                      InteractionParameters(headway_s=1.0, occupancy_weight=-50.0))
    assert u.pass_noyield[0] == pytest.approx(u.pass_yield[0])  # I not yielding changes nothing


def test_a_committed_target_close_to_a_near_interacting_vehicle_pays_for_sharing_the_zone():
    # T 12 m before at 9 m/s, I 8 m before at 8 m/s: they meet in the zone.
    o = pair_outcomes(hist(-12.0, 9.0), np.array([-8.0]), np.array([8.0]), np.array([-6.0]), MODEL)
    zones = o.zone_times()
    assert shared_zone_time(zones.target_in, zones.target_out, zones, 0.0)[0] > 0.0
    p = InteractionParameters(occupancy_weight=-50.0, wait_weight=-1.0, headway_s=0.5)
    u = interactive_outcome_utilities(o.u_pass, o.u_yield_path, o.u_brake_path, zones, p)
    assert u.pass_noyield[0] < u.yield_[0] < u.pass_yield[0] + 1e-9
    more = interactive_outcome_utilities(o.u_pass, o.u_yield_path, o.u_brake_path, zones,
                                         replace(p, occupancy_weight=-100.0))
    assert more.pass_noyield[0] < u.pass_noyield[0]


def test_outcomes_do_not_depend_on_the_batch():
    rng = np.random.default_rng(3)
    n = 8
    s0, v0 = -rng.uniform(3, 35, n), rng.uniform(0, 10, n)
    h = np.stack([s0 - 2 * v0 * 0.1, s0 - v0 * 0.1, s0], axis=1)
    sI, vI = -rng.uniform(5, 55, n), rng.uniform(0, 10, n)
    line = np.where(rng.uniform(size=n) < 0.5, -4.0, np.nan)
    batch = pair_outcomes(h, sI, vI, line, MODEL)
    for i in (0, 3, 7):
        one = pair_outcomes(h[i:i + 1], sI[i:i + 1], vI[i:i + 1], line[i:i + 1], MODEL)
        for name in ("u_pass", "u_yield_path", "u_brake_path", "t_target_in", "t_brake_out", "t_interacting_out"):
            assert getattr(one, name)[0] == pytest.approx(getattr(batch, name)[i], abs=1e-9)
