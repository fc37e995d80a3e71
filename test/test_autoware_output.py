"""PredictedObjects with every object (ros.autoware_output, plain functions): targets get their two modes with
the model's probabilities, the others their constant-speed path along the map's paths (or straight), classes and
shapes pass through from TrackedObjects; the companion keeps every upstream object but the targets as it came."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpt_predictor.formats.modes import Mode, ModeOutput
from cpt_predictor.formats.predicted_objects_cdr import PredictedObjectsRecord, decode, encode
from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.ros.autoware_output import (
    MAX_FRAME_INPUTS,
    FrameObjects,
    companion_message,
    object_uuid,
    record_of_state,
    record_of_tracked,
    state_of_record,
    with_paths,
)
from cpt_predictor.scene.reference_path import ReferencePath

TIMES = np.arange(1, 31) * 0.1
PATH = ReferencePath(np.column_stack([np.linspace(-50.0, 50.0, 101), np.zeros(101)]), name="east")


def _mode(decision: str, p: float) -> Mode:
    return Mode(decision, p, 0.1, tuple(range(30)), tuple(float(k) for k in range(30)), (0.0,) * 30, (0.0,) * 30)


def _row(target: str, p: float, ttc: float = 2.0) -> dict:
    return {"target_id": target, "interacting_id": "i", "ttc_interacting": ttc, "p_pass": p,
            "modes": [_mode("pass", p), _mode("yield", 1 - p)]}


def test_a_target_gets_its_modes_and_the_others_their_constant_speed_paths():
    states = [ObjectState("t", 0, -20.0, 0.5, 0.0, 5.0), ObjectState("on", 0, 0.0, 1.0, 0.1, 8.0),
              ObjectState("off", 0, 0.0, 30.0, math.pi / 2, 2.0), ObjectState("against", 0, 10.0, 0.0, math.pi, 4.0)]
    records = [record_of_state(s) for s in states]
    rows = [_row("t", 0.3, ttc=5.0), _row("t", 0.8, ttc=1.0)]  # the first-arriving interacting vehicle's pair
    out = with_paths(records, states, rows, [PATH], TIMES, 0.1)
    assert [len(o.paths) for o in out] == [2, 1, 1, 1]
    assert [p.confidence for p in out[0].paths] == pytest.approx([0.8, 0.2])
    on = out[1].paths[0].poses
    np.testing.assert_allclose(on[:, 1], 0.0, atol=1e-9)  # on the path, at its arc length + v t
    np.testing.assert_allclose(on[:, 0], 0.0 + 8.0 * TIMES, atol=1e-9)
    off = out[2].paths[0].poses  # straight along its heading
    np.testing.assert_allclose(off[:, 1], 30.0 + 2.0 * TIMES, atol=1e-9)
    against = out[3].paths[0].poses
    np.testing.assert_allclose(against[:, 0], 10.0 - 4.0 * TIMES, atol=1e-9)
    assert all(o.paths[0].confidence == 1.0 for o in out[1:]) and out[1].paths[0].time_step == (0, 100_000_000)
    assert [o.uuid for o in out] == [object_uuid(s.object_id) for s in states]
    assert all(o.classification == [(1, 1.0)] for o in out)  # CAR: odometry carries no class


def test_ids_that_are_uuids_stay_and_others_get_a_stable_uuid():
    hexid = "000102030405060708090a0b0c0d0e0f"
    assert object_uuid(hexid) == bytes(range(16))
    assert object_uuid("car7") == object_uuid("car7") != object_uuid("car8")


def test_a_tracked_object_passes_through_with_its_class_shape_and_covariances():
    from cpt_predictor.ros.custom_types import typestore

    store = typestore()
    t = store.types
    obj = t["autoware_perception_msgs/msg/TrackedObject"](
        object_id=t["unique_identifier_msgs/msg/UUID"](uuid=np.arange(16, dtype=np.uint8)),
        existence_probability=0.7,
        classification=[t["autoware_perception_msgs/msg/ObjectClassification"](label=7, probability=0.9)],
        kinematics=t["autoware_perception_msgs/msg/TrackedObjectKinematics"](
            pose_with_covariance=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=0.5),
                                                 orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0,
                                                                                               z=math.sin(0.5),
                                                                                               w=math.cos(0.5))),
                covariance=np.arange(36, dtype=float)),
            twist_with_covariance=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](linear=t["geometry_msgs/msg/Vector3"](x=3.0, y=4.0, z=0.0),
                                                   angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.1)),
                covariance=np.ones(36)),
            acceleration_with_covariance=t["geometry_msgs/msg/AccelWithCovariance"](
                accel=t["geometry_msgs/msg/Accel"](linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                   angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36)),
            orientation_availability=2, is_stationary=False),
        shape=t["autoware_perception_msgs/msg/Shape"](
            type=0, footprint=t["geometry_msgs/msg/Polygon"](points=[]),
            dimensions=t["geometry_msgs/msg/Vector3"](x=0.6, y=0.5, z=1.7)))
    rec = record_of_tracked(obj)
    assert rec.uuid == bytes(range(16)) and rec.classification == [(7, pytest.approx(0.9))]
    np.testing.assert_array_equal(rec.pose_covariance, np.arange(36))
    np.testing.assert_array_equal(rec.dimensions, [0.6, 0.5, 1.7])
    st = state_of_record(rec)
    assert (st.x, st.y, st.speed) == (1.0, 2.0, 5.0) and st.heading == pytest.approx(1.0)
    out = with_paths([rec], [st], [], [PATH], TIMES, 0.1)
    back = decode(encode(PredictedObjectsRecord(1, 0, "map", out))).objects[0]
    assert back.classification == [(7, pytest.approx(0.9))] and back.existence_probability == pytest.approx(0.7)
    np.testing.assert_array_equal(back.dimensions, rec.dimensions)


def test_the_companion_keeps_every_object_and_replaces_only_the_targets_paths():
    states = [ObjectState(object_uuid(f"o{i}").hex(), 0, float(i), 0.0, 0.0, 3.0) for i in range(4)]
    upstream = PredictedObjectsRecord(5, 100, "map", with_paths([record_of_state(s) for s in states], states, [],
                                                                [PATH], TIMES, 0.1))
    target = states[2].object_id
    out = companion_message(upstream, [_row(target, 0.6)])
    assert [o.uuid for o in out.objects] == [o.uuid for o in upstream.objects]
    for i, (a, b) in enumerate(zip(upstream.objects, out.objects, strict=True)):
        if i == 2:
            assert [p.confidence for p in b.paths] == pytest.approx([0.6, 0.4]) and len(a.paths) == 1
        else:
            assert encode(PredictedObjectsRecord(0, 0, "", [a])) == encode(PredictedObjectsRecord(0, 0, "", [b]))


def test_frame_objects_give_back_every_kept_message_whose_frame_never_comes():
    released = []
    frames = FrameObjects("map", "ego", [PATH], ModeOutput(), companion=True, release=released.append)
    for stamp in (100, 200, 300):
        frames.keep(stamp, f"msg{stamp}")
    assert frames.take(300) == "msg300" and released == ["msg100", "msg200"]  # 100 and 200 never came: out as they came
    assert frames.take(400) is None
    for stamp in range(MAX_FRAME_INPUTS + 2):
        frames.keep(stamp, stamp)
    assert released[2:] == [0, 1]  # bounded: the oldest go first


def test_frame_objects_are_every_object_but_the_ego_or_the_companions_upstream():
    states = {"t": ObjectState("t", 0, -20.0, 0.5, 0.0, 5.0), "ego": ObjectState("ego", 0, 0.0, 1.0, 0.1, 8.0),
              "o": ObjectState("o", 0, 0.0, 30.0, math.pi / 2, 2.0)}
    out = ModeOutput()
    own = FrameObjects("map", "ego", [PATH], out, companion=False, release=lambda m: None)
    msg = own.message(1500, [_row("t", 0.7)], states, None)
    assert (msg.sec, msg.nanosec, msg.frame_id) == (1, 500_000_000, "map")
    assert [o.uuid for o in msg.objects] == [object_uuid("t"), object_uuid("o")]
    assert len(msg.objects[0].paths) == 2 and len(msg.objects[1].paths[0].poses) == out.steps
    upstream = PredictedObjectsRecord(1, 0, "map", [record_of_state(states["o"])])
    companion = FrameObjects("map", "ego", [PATH], out, companion=True, release=lambda m: None)
    assert companion.message(1000, [_row("t", 0.7)], states, upstream).objects == upstream.objects
