"""The node's fast path for its input messages: the few fields it needs, straight from CDR bytes.

A little-endian (the usual) ``nav_msgs/msg/Odometry``, ``geometry_msgs/msg/PoseStamped`` or
``autoware_perception_msgs/msg/TrackedObjects`` in XCDR1 is parsed with precompiled :mod:`struct`
formats into plain tuples, ~5x faster than building the whole message (rosbags' deserializer, ~13 us
per Odometry; a TrackedObjects of 200 objects: see docs/performance.md).  Anything unusual (big-endian data,
a string without its terminator or not UTF-8, a truncated or over-long buffer) returns ``None``,
and the caller falls back to the full deserializer, which accepts or rejects it with its own
error: these functions never accept what rosbags rejects, nor read a value differently (see
``test/test_ros_cdr_fast.py``).

No ROS import.
"""

from __future__ import annotations

import struct

import numpy as np

from cpt_predictor.formats.autoware import TrackedObjectFields, TrackedObjectsFields
from cpt_predictor.formats.predicted_objects_cdr import ObjectRecord, PredictedObjectsRecord
from cpt_predictor.formats.track_messages import OdometryFields, PoseFields

#: ``header.stamp.sec``, ``header.stamp.nanosec``, the length of ``header.frame_id`` (from byte 4).
_HEADER = struct.Struct("<iII")
_U32 = struct.Struct("<I")
#: ``pose.position`` (x, y, z) and ``pose.orientation`` (x, y, z, w).
_POSE = struct.Struct("<7d")
#: ``twist.linear`` (x, y).
_XY = struct.Struct("<2d")
#: Bytes of ``PoseWithCovariance`` + ``TwistWithCovariance``: 7 + 36 + 6 + 36 float64.
_ODOMETRY_TAIL = 8 * (7 + 36 + 6 + 36)
#: Offset of ``twist.twist.linear`` from the start of ``pose``.
_TWIST_OFFSET = 8 * (7 + 36)
#: Bytes of ``geometry_msgs/Pose``.
_POSE_BYTES = 8 * 7
#: A footprint without points (shared, read-only).
_NO_POINTS = np.zeros((0, 3), dtype=np.float32)
_NO_POINTS.flags.writeable = False
#: rosbags accepts up to 3 bytes of padding after the last field.
_MAX_PADDING = 3


def _string(raw: bytes, at: int) -> tuple[str, int] | None:
    """(the CDR string whose length is at ``at``, the offset after it), or None if it is malformed."""
    if at + 4 > len(raw):
        return None
    (size,) = _U32.unpack_from(raw, at)
    end = at + 4 + size
    if size < 1 or end > len(raw) or raw[end - 1] != 0:
        return None
    try:
        return raw[at + 4:end - 1].decode(), end
    except UnicodeDecodeError:
        return None


def _header(raw: bytes) -> tuple[int, int, str, int] | None:
    """(sec, nanosec, frame_id, offset after it) of a little-endian CDR message starting with a Header."""
    if len(raw) < 16 or raw[0] != 0 or raw[1] != 1:
        return None
    sec, nanosec, _ = _HEADER.unpack_from(raw, 4)
    frame = _string(raw, 12)
    if frame is None:
        return None
    return sec, nanosec, frame[0], frame[1]


def _aligned(offset: int, to: int) -> int:
    """``offset`` (from the buffer's start) aligned as CDR aligns: relative to the body after the encapsulation."""
    return ((offset - 4 + to - 1) & -to) + 4


def odometry_fields(raw: bytes) -> OdometryFields | None:
    """The :class:`~cpt_predictor.formats.track_messages.OdometryFields` of an Odometry's CDR bytes, or None."""
    head = _header(raw)
    if head is None:
        return None
    sec, nanosec, frame_id, at = head
    child = _string(raw, _aligned(at, 4))
    if child is None:
        return None
    child_frame_id, at = child
    pose = _aligned(at, 8)
    end = pose + _ODOMETRY_TAIL
    if end > len(raw) or end + _MAX_PADDING < len(raw):
        return None
    x, y, _, qx, qy, qz, qw = _POSE.unpack_from(raw, pose)
    vx, vy = _XY.unpack_from(raw, pose + _TWIST_OFFSET)
    return OdometryFields(sec, nanosec, frame_id, child_frame_id, x, y, qx, qy, qz, qw, vx, vy)


def pose_stamped_fields(raw: bytes) -> PoseFields | None:
    """The :class:`~cpt_predictor.formats.track_messages.PoseFields` of a PoseStamped's CDR bytes, or None."""
    head = _header(raw)
    if head is None:
        return None
    sec, nanosec, frame_id, at = head
    pose = _aligned(at, 8)
    end = pose + _POSE_BYTES
    if end > len(raw) or end + _MAX_PADDING < len(raw):
        return None
    x, y, _, qx, qy, qz, qw = _POSE.unpack_from(raw, pose)
    return PoseFields(sec, nanosec, frame_id, x, y, qx, qy, qz, qw)


#: ``TrackedObjectKinematics`` up to ``orientation_availability``: pose, twist and acceleration with their
#: covariances, 3 x (6 or 7 + 36) float64.
_KINEMATICS_BYTES = 8 * (7 + 36 + 6 + 36 + 6 + 36)
_F32 = struct.Struct("<f")
#: position (x, y), z skipped, orientation (x, y, z, w)
_POSE_XY_Q = struct.Struct("<2d8x4d")
#: The least a TrackedObject can take: uuid, existence probability, an empty classification, the
#: kinematics and its two bytes, the shape's type, an empty footprint, the dimensions (alignment aside).
_MIN_OBJECT_BYTES = 16 + 4 + 4 + _KINEMATICS_BYTES + 2 + 1 + 4 + 24


def tracked_objects_fields(raw: bytes) -> TrackedObjectsFields | None:
    """The :class:`~cpt_predictor.formats.autoware.TrackedObjectsFields` of a TrackedObjects's CDR bytes, or None.

    Per object: ``object_id.uuid``, every ``classification`` (label, probability), the pose's position and
    orientation, the twist's linear x/y and ``orientation_availability``; the rest (existence probability,
    covariances, acceleration, ``is_stationary``, the shape) is skipped over, as rosbags reads it.
    """
    parsed = _tracked_objects(raw, records=False)
    return None if parsed is None else parsed[0]


def tracked_objects_records(raw: bytes) -> tuple[TrackedObjectsFields, PredictedObjectsRecord] | None:
    """:func:`tracked_objects_fields` and every object as it came (the node's PredictedObjects of every object,
    ``ros.autoware_output.record_of_tracked`` of the message: covariances, acceleration, shape), or None."""
    return _tracked_objects(raw, records=True)


def _tracked_objects(raw: bytes, records: bool) -> tuple[TrackedObjectsFields, PredictedObjectsRecord | None] | None:
    head = _header(raw)
    if head is None:
        return None
    sec, nanosec, frame_id, at = head
    size = len(raw)
    at = _aligned(at, 4)
    if at + 4 > size:
        return None
    (count,) = _U32.unpack_from(raw, at)
    at += 4
    if count * _MIN_OBJECT_BYTES > size - at:
        return None
    u32, f32 = _U32.unpack_from, _F32.unpack_from
    objects, kept = [], []
    if records:
        # every float64 and float32 of the body at once, as read-only views of the (immutable) bytes: an object's
        # arrays are slices of them (a copy of each per object was ~2/3 of this decoder's time at 500 objects)
        if not isinstance(raw, bytes):
            raw = bytes(raw)
        words = np.frombuffer(raw, "<f8", (size - 4) // 8, 4)
        singles = np.frombuffer(raw, "<f4", (size - 4) // 4, 4)
    try:
        for _ in range(count):
            uuid = raw[at:at + 16]
            at = _aligned(at + 16, 4)
            existence = f32(raw, at)[0]
            at += 4
            (n_cls,) = u32(raw, at)
            at += 4
            if n_cls * 8 > size - at:
                return None
            cls = []
            for _ in range(n_cls):
                label = raw[at]
                at = _aligned(at + 1, 4)
                cls.append((label, f32(raw, at)[0]))
                at += 4
            kin = _aligned(at, 8)
            x, y, qx, qy, qz, qw = _POSE_XY_Q.unpack_from(raw, kin)
            vx, vy = _XY.unpack_from(raw, kin + _TWIST_OFFSET)
            at = kin + _KINEMATICS_BYTES
            availability = raw[at]
            shape_type = raw[at + 2]
            at = _aligned(at + 3, 4)  # orientation_availability, is_stationary, shape.type
            (n_points,) = u32(raw, at)
            points = at + 4
            at = points + 12 * n_points  # footprint: Point32[]
            dims = _aligned(at, 8)
            at = dims + 24  # dimensions: Vector3
            if at > size:
                return None
            objects.append(TrackedObjectFields(uuid, tuple(cls), availability, x, y, qx, qy, qz, qw, vx, vy))
            if records:
                w = (kin - 4) >> 3
                k = words[w:w + _KINEMATICS_BYTES // 8]
                f = (points - 4) >> 2
                d = (dims - 4) >> 3
                kept.append(ObjectRecord(
                    uuid=bytes(uuid), existence_probability=existence, classification=list(cls),
                    pose=k[0:7], pose_covariance=k[7:43], twist=k[43:49], twist_covariance=k[49:85],
                    accel=k[85:91], accel_covariance=k[91:127], shape_type=shape_type,
                    footprint=singles[f:f + 3 * n_points].reshape(-1, 3) if n_points else _NO_POINTS,
                    dimensions=words[d:d + 3]))
    except (IndexError, struct.error, ValueError):  # ran past the end
        return None
    if at > size or at + _MAX_PADDING < size:
        return None
    fields = TrackedObjectsFields(sec, nanosec, frame_id, objects)
    return fields, (PredictedObjectsRecord(sec, nanosec, frame_id, kept) if records else None)
