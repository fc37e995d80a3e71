"""The node's fast CDR readers accept exactly what rosbags' deserializer accepts, with the same values."""

from __future__ import annotations

import math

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
