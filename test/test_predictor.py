"""The predictor core: history windows, pair formation, rejections, resets (no ROS)."""

from collections import Counter

import numpy as np
import pytest

from cpt_predictor.online.predictor import ObjectState, Predictor, PredictorConfig, ZonePaths


class AxisTracker:
    """On the path when near the axis and heading along it; s = coordinate - 50 (CP at 50 m)."""

    def __init__(self, axis):
        self.axis = axis

    def update(self, ids, xy, heading):
        along, across = (xy[:, 0], xy[:, 1]) if self.axis == "x" else (xy[:, 1], xy[:, 0])
        want = 0.0 if self.axis == "x" else np.pi / 2
        on = (np.abs(across) < 2.0) & (np.abs(np.angle(np.exp(1j * (heading - want)))) < 0.5)
        return on, along - 50.0

    def forget(self, object_id):
        pass

    def reset(self):
        pass


def make_predictor(**cfg):
    zones = [ZonePaths("z", "merge", "ring", -2.0)]
    return Predictor(zones, {"merge": AxisTracker("x"), "ring": AxisTracker("y")}, PredictorConfig(**cfg))


def run(pred, n_frames, t0=0, speed_T=10.0, speed_I=8.0, start_T=0.0, start_I=0.0):
    results = []
    for k in range(n_frames):
        t = t0 + 100 * k
        states = [
            ObjectState("T", t, start_T + speed_T * k * 0.1, 0.0, 0.0, speed_T),
            ObjectState("I", t, 0.0, start_I + speed_I * k * 0.1, np.pi / 2, speed_I),
        ]
        results.append(pred.step(t, states))
    return results


def test_pair_appears_once_window_is_full_and_windows_are_exact():
    pred = make_predictor()
    res = run(pred, 12, start_T=15.0, start_I=0.0)
    assert [len(r.keys) for r in res[:9]] == [0] * 9
    r = res[9]
    assert [(k.zone_id, k.target_id, k.interacting_id, k.t_ms) for k in r.keys] == [("z", "T", "I", 900)]
    np.testing.assert_allclose(r.windows.s_T[0], 15.0 + np.arange(10) * 1.0 - 50.0)
    np.testing.assert_allclose(r.windows.s_I[0], np.arange(10) * 0.8 - 50.0)
    np.testing.assert_allclose(r.windows.v_T[0], 10.0)
    assert r.windows.stop_line_s[0] == -2.0


def test_distance_gates():
    # Target 45 m before the CP: outside the 40 m default, inside a 50 m gate.
    res = run(make_predictor(), 10, speed_T=0.0, start_T=5.0, start_I=10.0)
    assert res[-1].keys == []
    res = run(make_predictor(max_target_dist_m=50.0), 10, speed_T=0.0, start_T=5.0, start_I=10.0)
    assert len(res[-1].keys) == 1
    # Interacting vehicle past the conflict point: no pair.
    res = run(make_predictor(), 10, start_T=15.0, start_I=51.0)
    assert res[-1].keys == []


def test_rejections_are_counted_not_raised():
    pred = make_predictor()
    c = Counter()
    assert pred.add_frame([ObjectState("A", 0, 1.0, 0.0, 0.0, 1.0)], c) == 1
    assert pred.add_frame([ObjectState("A", 0, 1.0, 0.0, 0.0, 1.0)], c) == 0
    assert pred.add_frame([ObjectState("A", -100, 1.0, 0.0, 0.0, 1.0)], c) == 0
    bad = [ObjectState("A", 100, float("nan"), 0.0, 0.0, 1.0), ObjectState("B", 100, 1.0, float("inf"), 0.0, 1.0),
           ObjectState("C", 100, 1.0, 0.0, 0.0, float("inf")), ObjectState("D", 100, 1.0, 0.0, 0.0, 1.0),
           ObjectState("D", 100, 1.0, 0.0, 0.0, 1.0)]
    assert pred.add_frame(bad, c) == 1
    assert c == Counter(duplicate_stamp=2, out_of_order_stamp=1, non_finite_pose=2, non_finite_speed=1)
    assert pred.rejected == c


def test_speed_estimated_when_unknown():
    pred = make_predictor()
    for k in range(10):
        pred.add_frame([ObjectState("T", 100 * k, 20.0 + 0.5 * k, 0.0, 0.0),
                        ObjectState("I", 100 * k, 0.0, 10.0, np.pi / 2, 0.0)])
    r = pred.pairs_at(900)
    np.testing.assert_allclose(r.windows.v_T[0, 1:], 5.0)


def test_gap_in_history_makes_window_incomplete():
    pred = make_predictor()
    for k in [0, 1, 2, 3, 7, 8, 9, 10, 11, 12]:
        pred.step(100 * k, [ObjectState("T", 100 * k, 20.0 + k, 0.0, 0.0, 10.0),
                            ObjectState("I", 100 * k, 0.0, 10.0 + k, np.pi / 2, 8.0)])
    assert pred.pairs_at(1200).keys == []  # window 300..1200 spans the 400 ms gap
    pred.step(1300, [ObjectState("T", 1300, 33.0, 0.0, 0.0, 10.0), ObjectState("I", 1300, 0.0, 23.0, 1.57, 8.0)])
    pred.step(1400, [ObjectState("T", 1400, 34.0, 0.0, 0.0, 10.0), ObjectState("I", 1400, 0.0, 24.0, 1.57, 8.0)])
    pred.step(1500, [ObjectState("T", 1500, 35.0, 0.0, 0.0, 10.0), ObjectState("I", 1500, 0.0, 25.0, 1.57, 8.0)])
    pred.step(1600, [ObjectState("T", 1600, 36.0, 0.0, 0.0, 10.0), ObjectState("I", 1600, 0.0, 26.0, 1.57, 8.0)])
    assert len(pred.pairs_at(1600).keys) == 1


def test_time_going_back_is_rejected_per_object_reset_clears_and_stale_objects_are_dropped():
    pred = make_predictor()
    run(pred, 12, start_T=15.0)
    assert set(pred.tracks) == {"T", "I"}
    res = run(pred, 3, t0=0, start_T=15.0)
    # the predictor never decides that time jumped (the frame assembler does): old stamps are rejected
    assert pred.resets == 0 and res[0].rejected == Counter(out_of_order_stamp=2)
    pred.reset()
    res = run(pred, 3, t0=0, start_T=15.0)
    assert pred.resets == 1 and not res[0].rejected
    assert res[-1].keys == []  # history cleared: the window must fill again
    pred.step(5000, [ObjectState("X", 5000, 1.0, 0.0, 0.0, 1.0)])
    assert set(pred.tracks) == {"X"}


def test_heading_decides_membership():
    pred = make_predictor()
    for k in range(10):  # driving the wrong way along the merging axis
        pred.step(100 * k, [ObjectState("T", 100 * k, 30.0 - k, 0.0, np.pi, 10.0),
                            ObjectState("I", 100 * k, 0.0, 10.0 + k, np.pi / 2, 8.0)])
    assert pred.pairs_at(900).keys == []


def test_missing_tracker_is_a_clear_error():
    with pytest.raises(ValueError, match="no path tracker for path 'ring'"):
        Predictor([ZonePaths("z", "merge", "ring", 0.0)], {"merge": AxisTracker("x")})


class LateralAxisTracker(AxisTracker):
    """AxisTracker that also gives the lateral offset d (the coordinate across the axis)."""

    def update(self, ids, xy, heading):
        on, s = super().update(ids, xy, heading)
        return on, s, (xy[:, 0] if self.axis == "y" else xy[:, 1])


def test_the_interacting_vehicles_route_cues_come_with_the_windows():
    from cpt_predictor.scene.reference_path import ReferencePath
    from cpt_predictor.scene.routes import exit_from_polyline

    ring = ReferencePath(np.column_stack([np.zeros(81), np.linspace(0.0, 80.0, 81)]), s_origin=50.0)
    # an exit to the right of the ring (x > 0 is the right of a path heading +y) branching off at s = -20
    exit_ = exit_from_polyline(ring, np.column_stack([np.linspace(0.0, 8.0, 9), np.linspace(30.0, 40.0, 9)]))
    zones = [ZonePaths("z", "merge", "ring", -2.0, exits=(exit_,))]
    pred = Predictor(zones, {"merge": AxisTracker("x"), "ring": LateralAxisTracker("y")}, PredictorConfig())
    res = run(pred, 10, start_T=15.0, start_I=0.0)[-1]
    w = res.windows
    assert w.exit_gap.shape == (1, 4) and w.exit_gap[0, 0] == pytest.approx(-20.0 - w.s_I[0, -1])
    assert w.exit_cues[0, 0] == pytest.approx(0.0)  # I on the ring's centerline
    plain = run(make_predictor(), 10, start_T=15.0, start_I=0.0)[-1].windows
    assert np.isinf(plain.exit_gap).all()  # no exits: no candidates
