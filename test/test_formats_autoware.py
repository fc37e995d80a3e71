"""The ``autoware`` input style without ROS (cpt_predictor.formats.autoware): TrackedObjects built with the
rosbags typestore and, where the built interface packages are importable, with rclpy's classes, read into
the same ObjectStates as the equivalent Odometry messages (one decoder)."""

import math
from collections import Counter

import numpy as np
import pytest
from rosbags.typesys.store import Nodetype

from cpt_predictor.formats import autoware as aw
from cpt_predictor.formats.track_messages import InputError, ObjectState, observed_state, odometry_fields_of
from cpt_predictor.ros.custom_types import typestore

STORE = typestore()
STAMP = (12, 300_000_000)  # 12.3 s -> 12300 ms


def _base_default(name: str):
    if name == "string":
        return ""
    if name == "bool":
        return False
    return 0.0 if name.startswith("float") else 0


def _default(typename: str):
    """A rosbags message of ``typename`` with every field zero / empty (rclpy's defaults)."""
    kwargs = {}
    for name, (nodetype, arg) in STORE.fielddefs[typename][1]:
        if nodetype == Nodetype.BASE:
            kwargs[name] = _base_default(arg[0])
        elif nodetype == Nodetype.NAME:
            kwargs[name] = _default(arg)
        else:
            (sub_type, sub_arg), n = arg
            if sub_type == Nodetype.BASE and sub_arg[0] not in ("string", "bool"):
                kwargs[name] = np.zeros(n if nodetype == Nodetype.ARRAY else 0, dtype=np.dtype(sub_arg[0]))
            else:
                kwargs[name] = [] if nodetype == Nodetype.SEQUENCE else [_base_default(sub_arg[0])] * n
    return STORE.types[typename](**kwargs)


def _rclpy_new():
    pytest.importorskip("rclpy")
    try:
        from cpt_predictor.ros.message_types import message_class

        message_class("autoware_perception_msgs/msg/TrackedObjects")
    except LookupError as exc:
        pytest.skip(f"rclpy's autoware_perception_msgs not importable (source scripts/ros_env.sh): {exc}")
    return lambda typename: message_class(typename)()


BACKENDS = {"rosbags": lambda: _default, "rclpy": _rclpy_new}


def _uuid(i: int) -> np.ndarray:
    return (np.arange(16, dtype=np.uint8) + 16 * i).astype(np.uint8)


def _object(new, i, classes, x=1000.0, y=-50.0, psi=0.3, v=(7.5, 0.25), availability=aw.ORIENTATION_AVAILABLE,
            quaternion=None):
    o = new("autoware_perception_msgs/msg/TrackedObject")
    o.object_id.uuid = _uuid(i)
    o.existence_probability = 0.875
    cls = []
    for label, p in classes:
        c = new("autoware_perception_msgs/msg/ObjectClassification")
        c.label, c.probability = label, p
        cls.append(c)
    o.classification = cls
    kin = o.kinematics
    pose = kin.pose_with_covariance.pose
    pose.position.x, pose.position.y = x, y
    q = quaternion if quaternion is not None else (0.0, 0.0, math.sin(psi / 2), math.cos(psi / 2))
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    kin.twist_with_covariance.twist.linear.x, kin.twist_with_covariance.twist.linear.y = v
    kin.twist_with_covariance.twist.angular.z = 0.05
    kin.orientation_availability = availability
    return o


def _objects(new, objects, frame="map"):
    msg = new("autoware_perception_msgs/msg/TrackedObjects")
    msg.header.stamp.sec, msg.header.stamp.nanosec = STAMP
    msg.header.frame_id = frame
    msg.objects = list(objects)
    return msg


@pytest.fixture(params=sorted(BACKENDS))
def new(request):
    return BACKENDS[request.param]()


def test_constants():
    assert aw.TRACKED_OBJECTS_TOPIC == "/perception/object_recognition/tracking/objects"
    assert aw.TRACKED_OBJECTS_TYPE == "autoware_perception_msgs/msg/TrackedObjects"
    assert aw.TRACKED_OBJECTS_TYPE in STORE.types
    consts = dict((name, value) for name, _, value in
                  STORE.fielddefs["autoware_perception_msgs/msg/ObjectClassification"][0])
    assert {v: consts[k] for v, k in aw.LABEL_NAMES.items()} == {v: v for v in aw.LABEL_NAMES}
    assert len(consts) == len(aw.LABEL_NAMES)
    kin = dict((name, value) for name, _, value in
               STORE.fielddefs["autoware_perception_msgs/msg/TrackedObjectKinematics"][0])
    assert (kin["UNAVAILABLE"], kin["SIGN_UNKNOWN"], kin["AVAILABLE"]) == (
        aw.ORIENTATION_UNAVAILABLE, aw.ORIENTATION_SIGN_UNKNOWN, aw.ORIENTATION_AVAILABLE)
    assert aw.DRIVEN_LABELS == {aw.CAR, aw.TRUCK, aw.BUS, aw.MOTORCYCLE}


def test_ids_values_and_class_filter(new):
    objs = [
        _object(new, 0, [(aw.CAR, 0.75), (aw.TRUCK, 0.25)], x=1000.0, y=-50.0, psi=0.3, v=(7.5, 0.25)),
        _object(new, 1, [(aw.PEDESTRIAN, 0.9), (aw.CAR, 0.1)]),
        _object(new, 2, [(aw.BICYCLE, 0.5), (aw.TRUCK, 0.5)]),  # first of equals: a bicycle
        _object(new, 3, []),  # unclassified: UNKNOWN
        _object(new, 4, [(aw.TRAILER, 0.3), (aw.MOTORCYCLE, 0.6)], x=1005.0, y=-51.0, psi=-2.5, v=(3.0, 0.0)),
        _object(new, 5, [(aw.BUS, 1.0)], availability=aw.ORIENTATION_UNAVAILABLE),
    ]
    res = aw.tracked_object_states(_objects(new, objs))
    assert res.skipped == Counter(not_a_vehicle=3, orientation_unavailable=1)
    assert res.errors == []
    assert res.labels == [aw.CAR, aw.MOTORCYCLE]
    car, moto = res.states
    assert car.object_id == "000102030405060708090a0b0c0d0e0f"
    assert moto.object_id == bytes(range(64, 80)).hex() and len(moto.object_id) == 32
    assert (car.t_ms, car.frame_id) == (12300, "map")
    assert (car.x, car.y) == (1000.0, -50.0)
    assert car.heading == pytest.approx(0.3, abs=1e-12)
    assert car.speed == pytest.approx(math.hypot(7.5, 0.25), rel=1e-12)
    assert moto.heading == pytest.approx(-2.5, abs=1e-12) and moto.speed == 3.0

    everything = aw.tracked_object_states(_objects(new, objs), classes=range(12))
    assert [s.object_id[:2] for s in everything.states] == ["00", "10", "20", "30", "40"]
    assert everything.skipped == Counter(orientation_unavailable=1)
    assert aw.tracked_object_states(_objects(new, objs), classes=aw.DRIVEN_LABELS).labels == [aw.CAR, aw.MOTORCYCLE]
    trailer = [_object(new, 6, [(aw.TRAILER, 1.0)])]
    assert aw.tracked_object_states(_objects(new, trailer)).labels == [aw.TRAILER]
    assert aw.tracked_object_states(_objects(new, trailer), classes=aw.DRIVEN_LABELS).skipped == Counter(
        not_a_vehicle=1)


def test_header_frame_is_passed_on_and_empty_message(new):
    res = aw.tracked_object_states(_objects(new, [_object(new, 0, [(aw.CAR, 1.0)])], frame="odom"))
    assert res.states[0].frame_id == "odom"  # the consumer rejects it (wrong_frame_id)
    empty = aw.tracked_object_states(_objects(new, []))
    assert (empty.states, empty.labels, empty.skipped, empty.errors) == ([], [], Counter(), [])


@pytest.mark.parametrize(("bad", "reason"), [
    ({"quaternion": (0.0, 0.0, 0.0, 0.0)}, "non_finite_pose"),
    ({"quaternion": (0.0, 0.0, math.nan, 1.0)}, "non_finite_pose"),
    ({"v": (math.inf, 0.0)}, "non_finite_twist"),
    ({"v": (1.0, math.nan)}, "non_finite_twist"),
])
def test_an_object_without_an_observation_raises_and_the_others_go_on(new, bad, reason):
    broken = _object(new, 1, [(aw.CAR, 1.0)], **bad)
    with pytest.raises(InputError) as exc:
        aw.tracked_object_state(broken, *STAMP, "map")
    assert exc.value.reason == reason and "101112131415161718191a1b1c1d1e1f" in str(exc.value)
    res = aw.tracked_object_states(_objects(new, [_object(new, 0, [(aw.CAR, 1.0)]), broken,
                                                  _object(new, 2, [(aw.BUS, 1.0)])]))
    assert [e.reason for e in res.errors] == [reason]
    assert [s.object_id[:2] for s in res.states] == ["00", "20"]


@pytest.mark.parametrize("uuid", [b"\x01" * 15, list(range(17)), [300] * 16, None])
def test_a_uuid_of_other_than_16_bytes_is_a_bad_object_id(uuid):
    with pytest.raises(InputError) as exc:
        aw.uuid_hex(uuid)
    assert exc.value.reason == "bad_object_id"
    assert aw.uuid_hex(bytes(range(16))) == aw.uuid_hex(list(range(16))) == aw.uuid_hex(np.arange(16, dtype=np.uint8))


def test_sign_unknown_heading_points_along_the_motion(new):
    def heading(psi, vx, availability=aw.ORIENTATION_SIGN_UNKNOWN):
        o = _object(new, 0, [(aw.CAR, 1.0)], psi=psi, v=(vx, 0.5), availability=availability)
        return aw.tracked_object_state(o, *STAMP, "map")

    assert heading(0.3, 5.0).heading == pytest.approx(0.3, abs=1e-12)
    assert heading(0.3, -5.0).heading == pytest.approx(0.3 - math.pi, abs=1e-12)
    assert heading(-0.3, -5.0).heading == pytest.approx(math.pi - 0.3, abs=1e-12)
    assert heading(0.3, -5.0).speed == pytest.approx(math.hypot(5.0, 0.5))
    assert heading(0.3, -5.0, aw.ORIENTATION_AVAILABLE).heading == pytest.approx(0.3, abs=1e-12)  # reversing


@pytest.mark.parametrize(("x", "y", "psi", "vx", "vy"), [
    (1000.0, -50.0, 0.3, 7.5, 0.25), (-3.25, 1e6, -3.0, 0.0, 0.0), (0.0, 0.0, math.pi, 12.0, -1.5)])
def test_odometry_and_tracked_object_of_one_state_give_the_same_observation(new, x, y, psi, vx, vy):
    odo = _default("nav_msgs/msg/Odometry")
    odo.header.stamp.sec, odo.header.stamp.nanosec = STAMP
    odo.header.frame_id = "map"
    oid = aw.uuid_hex(_uuid(3))
    odo.child_frame_id = oid
    q = odo.pose.pose.orientation
    odo.pose.pose.position.x, odo.pose.pose.position.y = x, y
    q.z, q.w = math.sin(psi / 2), math.cos(psi / 2)
    odo.twist.twist.linear.x, odo.twist.twist.linear.y = vx, vy
    from_odometry = observed_state(odometry_fields_of(odo), oid)

    res = aw.tracked_object_states(_objects(new, [_object(new, 3, [(aw.CAR, 1.0)], x=x, y=y, psi=psi, v=(vx, vy))]))
    assert res.states == [from_odometry]
    assert isinstance(from_odometry, ObjectState) and from_odometry.t_ms == 12300
