"""The node's fast CDR readers accept exactly what rosbags' deserializer accepts, with the same values."""

from __future__ import annotations

import math
from dataclasses import astuple

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.formats.track_messages import odometry_fields_of, pose_fields_of
from cpt_predictor.ros.cdr_fast import odometry_fields, pose_stamped_fields

typesys = pytest.importorskip("rosbags.typesys")
TS = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
T = TS.types
ODOM, POSE = "nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped"

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
names = st.text(max_size=12)


def _header(sec: int, nsec: int, frame: str):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame)


def _pose(v: list[float]):
    return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=v[0], y=v[1], z=v[2]),
                                       orientation=T["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5], w=v[6]))


def odometry_bytes(sec, nsec, frame, child, v, little_endian=True) -> bytes:
    vec = T["geometry_msgs/msg/Vector3"]
    msg = T[ODOM](
        header=_header(sec, nsec, frame), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(v[:7]), covariance=np.arange(36.0)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=vec(x=v[7], y=v[8], z=1.0), angular=vec(x=2.0, y=3.0, z=4.0)),
            covariance=-np.arange(36.0)))
    return bytes(TS.serialize_cdr(msg, ODOM, little_endian=little_endian))


def pose_bytes(sec, nsec, frame, v, little_endian=True) -> bytes:
    msg = T[POSE](header=_header(sec, nsec, frame), pose=_pose(v[:7]))
    return bytes(TS.serialize_cdr(msg, POSE, little_endian=little_endian))


def reference(raw: bytes, typename: str) -> tuple | None:
    """What the node takes from rosbags' message, or None where rosbags raises."""
    try:
        m = TS.deserialize_cdr(raw, typename)
    except Exception:  # noqa: BLE001 - any rejection
        return None
    return odometry_fields_of(m) if typename == ODOM else pose_fields_of(m)


def same(a: tuple | None, b: tuple | None) -> bool:
    if a is None or b is None:
        return a is b
    return len(a) == len(b) and all(x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
                                    for x, y in zip(a, b, strict=True))


@settings(max_examples=200, deadline=None)
@given(sec=st.integers(-2**31, 2**31 - 1), nsec=st.integers(0, 2**32 - 1), frame=names, child=names,
       v=st.lists(floats, min_size=9, max_size=9))
def test_odometry_fields_equal_rosbags(sec, nsec, frame, child, v):
    raw = odometry_bytes(sec, nsec, frame, child, v)
    fast = odometry_fields(raw)
    assert fast is not None and same(fast, reference(raw, ODOM))


@settings(max_examples=200, deadline=None)
@given(sec=st.integers(-2**31, 2**31 - 1), nsec=st.integers(0, 2**32 - 1), frame=names,
       v=st.lists(floats, min_size=7, max_size=7))
def test_pose_stamped_fields_equal_rosbags(sec, nsec, frame, v):
    raw = pose_bytes(sec, nsec, frame, v)
    fast = pose_stamped_fields(raw)
    assert fast is not None and same(fast, reference(raw, POSE))


damage = st.one_of(
    st.tuples(st.just("cut"), st.integers(0, 800)),
    st.tuples(st.just("pad"), st.integers(1, 12)),
    st.tuples(st.just("flip"), st.integers(0, 800), st.integers(1, 255)),
)


@settings(max_examples=400, deadline=None)
@given(frame=names, child=names, how=damage, kind=st.sampled_from([ODOM, POSE]))
def test_damaged_bytes_are_never_read_differently(frame, child, how, kind):
    """Truncated, padded or corrupted buffers: fast = rosbags where rosbags accepts, else None (the node then
    calls rosbags, which rejects them as malformed)."""
    v = [1.5, -2.0, 0.0, 0.0, 0.0, 0.6, 0.8, 3.0, 0.25]
    raw = bytearray(odometry_bytes(7, 8, frame, child, v) if kind == ODOM else pose_bytes(7, 8, frame, v))
    if how[0] == "cut":
        raw = raw[:how[1] % (len(raw) + 1)]
    elif how[0] == "pad":
        raw += bytes(how[1])
    else:
        raw[how[1] % len(raw)] ^= how[2]
    raw = bytes(raw)
    fast = odometry_fields(raw) if kind == ODOM else pose_stamped_fields(raw)
    ref = reference(raw, kind)
    assert fast is None or same(fast, ref), (fast, ref)


def test_big_endian_is_left_to_the_full_deserializer():
    v = [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 3.0, 4.0]
    raw = odometry_bytes(1, 2, "map", "5", v, little_endian=False)
    assert odometry_fields(raw) is None
    assert reference(raw, ODOM) == (1, 2, "map", "5", *v[:2], *v[3:9])
    assert pose_stamped_fields(pose_bytes(1, 2, "map", v, little_endian=False)) is None


# -- autoware_perception_msgs/msg/TrackedObjects --------------------------------------------------------------

TRACKED = "autoware_perception_msgs/msg/TrackedObjects"


@pytest.fixture(scope="module")
def aw_store():
    from cpt_predictor.ros.custom_types import typestore

    return typestore()


def tracked_objects_bytes(store, sec, nsec, frame, objects, little_endian=True) -> bytes:
    """A TrackedObjects of ``objects``: (uuid bytes, [(label, p)], availability, stationary, 9 floats, points)."""
    T = store.types
    vec = T["geometry_msgs/msg/Vector3"]
    msgs = []
    for uuid, cls, availability, stationary, v, points in objects:
        kin = T["autoware_perception_msgs/msg/TrackedObjectKinematics"](
            pose_with_covariance=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(v[:7]),
                                                                            covariance=np.arange(36.0)),
            twist_with_covariance=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(x=v[7], y=v[8], z=1.0), angular=vec(x=2.0, y=3.0, z=4.0)),
                covariance=-np.arange(36.0)),
            acceleration_with_covariance=T["geometry_msgs/msg/AccelWithCovariance"](
                accel=T["geometry_msgs/msg/Accel"](linear=vec(x=0.5, y=0.25, z=0.0), angular=vec(x=0.0, y=0.0, z=1.0)),
                covariance=np.full(36, 0.5)),
            orientation_availability=availability, is_stationary=stationary)
        shape = T["autoware_perception_msgs/msg/Shape"](
            type=1, footprint=T["geometry_msgs/msg/Polygon"](
                points=[T["geometry_msgs/msg/Point32"](x=float(i), y=-float(i), z=0.5) for i in range(points)]),
            dimensions=vec(x=4.5, y=1.8, z=1.5))
        msgs.append(T["autoware_perception_msgs/msg/TrackedObject"](
            object_id=T["unique_identifier_msgs/msg/UUID"](uuid=np.frombuffer(uuid, dtype=np.uint8).copy()),
            existence_probability=0.75,
            classification=[T["autoware_perception_msgs/msg/ObjectClassification"](label=lb, probability=p)
                            for lb, p in cls],
            kinematics=kin, shape=shape))
    msg = T[TRACKED](header=_header(sec, nsec, frame), objects=msgs)
    return bytes(store.serialize_cdr(msg, TRACKED, little_endian=little_endian))


def tracked_reference(store, raw: bytes):
    """Every field the node reads of rosbags' message (formats.autoware.tracked_objects_fields); None: it raises."""
    from cpt_predictor.formats.autoware import tracked_objects_fields as of_message

    try:
        m = store.deserialize_cdr(raw, TRACKED)
    except Exception:  # noqa: BLE001 - any rejection
        return None
    return of_message(m)


def same_tracked(a, b) -> bool:
    if a is None or b is None:
        return a is b
    if not same(tuple(a[:3]), tuple(b[:3])) or len(a.objects) != len(b.objects):
        return False
    for x, y in zip(a.objects, b.objects, strict=True):
        if bytes(x.uuid) != bytes(y.uuid) or int(x.orientation_availability) != int(y.orientation_availability):
            return False
        if len(x.classification) != len(y.classification) or not all(
                int(la) == int(lb) and same((float(pa),), (float(pb),))
                for (la, pa), (lb, pb) in zip(x.classification, y.classification, strict=True)):
            return False
        if not same(tuple(float(v) for v in x[3:]), tuple(float(v) for v in y[3:])):
            return False
    return True


f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
tracked_object = st.tuples(st.binary(min_size=16, max_size=16),
                           st.lists(st.tuples(st.integers(0, 255), f32), max_size=4), st.integers(0, 255),
                           st.booleans(), st.lists(floats, min_size=9, max_size=9), st.integers(0, 4))


@settings(max_examples=100, deadline=None)
@given(sec=st.integers(-2**31, 2**31 - 1), nsec=st.integers(0, 2**32 - 1), frame=names,
       objects=st.lists(tracked_object, max_size=5))
def test_tracked_objects_fields_equal_rosbags(aw_store, sec, nsec, frame, objects):
    """Every field the node reads (header, uuid, classification, pose, twist, orientation availability), and
    so the states of formats.autoware.tracked_object_states, equal rosbags' reading of the same bytes."""
    from cpt_predictor.formats.autoware import tracked_object_states
    from cpt_predictor.ros.cdr_fast import tracked_objects_fields

    raw = tracked_objects_bytes(aw_store, sec, nsec, frame, objects)
    fast = tracked_objects_fields(raw)
    ref = tracked_reference(aw_store, raw)
    assert fast is not None and same_tracked(fast, ref)
    a, b = tracked_object_states(fast, range(256)), tracked_object_states(ref, range(256))
    assert a.labels == b.labels and a.skipped == b.skipped and [str(e) for e in a.errors] == [str(e) for e in b.errors]
    assert all(same(astuple(x), astuple(y)) for x, y in zip(a.states, b.states, strict=True))
    # every object as it came (the node's PredictedObjects of every object): the records of rosbags' message
    from cpt_predictor.ros.autoware_output import record_of_tracked
    from cpt_predictor.ros.cdr_fast import tracked_objects_records

    fields, records = tracked_objects_records(raw)
    assert same_tracked(fields, ref) and (records.sec, records.nanosec, records.frame_id) == (sec, nsec, frame)
    msg = aw_store.deserialize_cdr(raw, TRACKED)
    for got, obj in zip(records.objects, msg.objects, strict=True):
        want = record_of_tracked(obj)
        assert got.uuid == want.uuid and got.shape_type == want.shape_type
        assert same((got.existence_probability,), (want.existence_probability,))
        assert len(got.classification) == len(want.classification) and all(
            la == lb and same((pa,), (pb,)) for (la, pa), (lb, pb) in zip(got.classification, want.classification,
                                                                          strict=True))
        for name in ("pose", "pose_covariance", "twist", "twist_covariance", "accel", "accel_covariance",
                     "footprint", "dimensions"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)


@settings(max_examples=200, deadline=None)
@given(frame=names, n=st.integers(0, 3), how=damage)
def test_damaged_tracked_objects_are_never_read_differently(aw_store, frame, n, how):
    from cpt_predictor.ros.cdr_fast import tracked_objects_fields

    objects = [(bytes(range(16 * i, 16 * i + 16)), [(1, 0.9), (3, 0.1)][:i + 1], 2, False,
                [1.5 * i, -2.0, 0.0, 0.0, 0.0, 0.6, 0.8, 3.0, 0.25], i) for i in range(n)]
    raw = bytearray(tracked_objects_bytes(aw_store, 7, 8, frame, objects))
    if how[0] == "cut":
        raw = raw[:how[1] * 7 % (len(raw) + 1)]
    elif how[0] == "pad":
        raw += bytes(how[1])
    else:
        raw[how[1] * 5 % len(raw)] ^= how[2]
    raw = bytes(raw)
    fast = tracked_objects_fields(raw)
    assert fast is None or same_tracked(fast, tracked_reference(aw_store, raw))
    from cpt_predictor.ros.cdr_fast import tracked_objects_records

    both = tracked_objects_records(raw)
    assert (both is None) == (fast is None) and (both is None or both[0] == fast)


def test_big_endian_tracked_objects_are_left_to_the_full_deserializer(aw_store):
    from cpt_predictor.ros.cdr_fast import tracked_objects_fields

    objects = [(bytes(16), [(1, 1.0)], 2, False, [1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 3.0, 4.0], 0)]
    raw = tracked_objects_bytes(aw_store, 1, 2, "map", objects, little_endian=False)
    assert tracked_objects_fields(raw) is None
    assert tracked_reference(aw_store, raw).objects[0].x == 1.0
