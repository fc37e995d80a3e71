"""How tracked objects travel over ROS 2: topic names, frames, the time base, and the field maths.

No ROS import: :mod:`cpt_predictor.ros.messages` builds and reads the actual messages with these
functions, and the bag tool, the replay tool and the node all share them.

Input styles
------------
``odometry`` (default)
    One topic, :data:`ODOMETRY_TOPIC` = ``/tracked_objects/odometry``, of ``nav_msgs/msg/Odometry``;
    one message per object and time step:

    * ``header.frame_id = "map"`` (:data:`MAP_FRAME`), the map's (UTM-projected) x/y frame;
    * ``child_frame_id = str(track_id)`` (decimal digits, e.g. ``"12"``), the object's body frame;
    * ``header.stamp`` = the observation time (see *Time base*);
    * ``pose.pose.position = (x, y, 0)``; ``pose.pose.orientation`` = the yaw ``psi_rad`` as the
      quaternion ``(0, 0, sin(psi/2), cos(psi/2))`` (:func:`yaw_quaternion`);
    * ``twist.twist.linear = (v_forward, v_lateral, 0)`` in the child (body) frame, as
      ``nav_msgs/Odometry`` and REP 105 specify: the world-frame ``(vx, vy)`` of the track file rotated
      by ``-psi`` (:func:`body_velocity`; inverse :func:`world_velocity`); angular twist 0;
    * covariances all zero (unknown).

``pose``
    One topic per object, ``/tracked_objects/track_<id>/pose`` (:func:`pose_topic`), of
    ``geometry_msgs/msg/PoseStamped`` with the same header, position and orientation as above and no
    velocity (a consumer differentiates positions).  ROS 2 forbids a name token that starts with a
    digit, so ``/tracked_objects/12/pose`` is not a valid topic: the id token carries the prefix
    ``track_``.  :data:`POSE_TOPIC_PATTERN` matches these names.

Length, width and agent type are not carried (neither message type has a place for them); a
consumer that needs them uses its own defaults.

Time base
---------
The track file's ``timestamp_ms`` maps to ROS time as ``stamp = STAMP_EPOCH_NS + timestamp_ms * 10^6``
nanoseconds with :data:`STAMP_EPOCH_NS` = 0: a message stamped 12.3 s is the track file's
``timestamp_ms = 12300`` (INTERACTION files start at 100 ms, so no stamp is the "unset" time 0).
A bag's message (receive) time equals the header stamp, and ``replay`` publishes that time on
``/clock``, so a node with ``use_sim_time`` sees the recording's own clock.  The inverse,
:func:`stamp_ms`, rounds to the nearest millisecond.

Predictions
-----------
The node publishes on ``~/predictions``; for the node named :data:`NODE_NAME` that is
:data:`PREDICTIONS_TOPIC` (schema in :mod:`cpt_predictor.formats.prediction_document`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from cpt_predictor.model.prospect import FloatArray

#: The frame of positions and of the header of every tracked-object message.
MAP_FRAME = "map"
#: Topic of the ``odometry`` input style.
ODOMETRY_TOPIC = "/tracked_objects/odometry"
#: Namespace of the per-object topics of the ``pose`` input style.
POSE_TOPIC_PREFIX = "/tracked_objects/track_"
#: Matches a per-object pose topic; group 1 is the track id.
POSE_TOPIC_PATTERN = re.compile(r"^/tracked_objects/track_(\d+)/pose$")
#: ROS time (ns) of ``timestamp_ms = 0``.
STAMP_EPOCH_NS = 0
#: Message types of the two input styles.
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
#: The predictor node's default name and its predictions topic (``~/predictions``).
NODE_NAME = "cpt_predictor"
PREDICTIONS_TOPIC = f"/{NODE_NAME}/predictions"
#: Input styles: name -> message type.
STYLES = {"odometry": ODOMETRY_TYPE, "pose": POSE_TYPE}

_DIGITS = re.compile(r"^[0-9]+$")


def pose_topic(track_id: int) -> str:
    """The per-object topic of the ``pose`` style, ``/tracked_objects/track_<id>/pose``."""
    track_id = int(track_id)
    if track_id < 0:
        raise ValueError(f"track id must be >= 0 for a pose topic, got {track_id}")
    return f"{POSE_TOPIC_PREFIX}{track_id}/pose"


def track_id_from_pose_topic(topic: str) -> int:
    """The track id in a ``pose``-style topic name; ValueError if the name does not match."""
    m = POSE_TOPIC_PATTERN.match(topic)
    if not m:
        raise ValueError(f"not a tracked-object pose topic (expected {POSE_TOPIC_PREFIX}<id>/pose): {topic!r}")
    return int(m.group(1))


def child_frame_id(track_id: int) -> str:
    """The ``child_frame_id`` of an object's odometry: its id in decimal."""
    track_id = int(track_id)
    if track_id < 0:
        raise ValueError(f"track id must be >= 0, got {track_id}")
    return str(track_id)


def track_id_from_child_frame(frame: str) -> int:
    """The track id in an odometry ``child_frame_id``; ValueError unless it is decimal digits."""
    if not isinstance(frame, str) or not _DIGITS.match(frame):
        raise ValueError(f"child_frame_id must be a track id in decimal digits, got {frame!r}")
    return int(frame)


def stamp_ns(timestamp_ms: ArrayLike) -> np.ndarray:
    """ROS time in integer nanoseconds of track-file ``timestamp_ms`` values (see *Time base*)."""
    ms = np.asarray(timestamp_ms)
    if ms.dtype.kind == "f":
        if not np.all(np.isfinite(ms)):
            raise ValueError("timestamp_ms must be finite")
        ms = np.rint(ms)
    return STAMP_EPOCH_NS + ms.astype(np.int64) * 1_000_000


def stamp_sec_nanosec(ns: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(sec, nanosec)`` of a ROS time in nanoseconds (``builtin_interfaces/Time`` fields)."""
    ns = np.asarray(ns, dtype=np.int64)
    if np.any(ns < 0):
        raise ValueError("a ROS stamp cannot be negative (timestamp_ms before STAMP_EPOCH_NS)")
    return ns // 1_000_000_000, ns % 1_000_000_000


def stamp_ms(sec: ArrayLike, nanosec: ArrayLike) -> np.ndarray | int:
    """Track-file ``timestamp_ms`` of a ROS stamp, rounded to the nearest millisecond.

    Python ints in, an int out (the node's per-message path: exact, no numpy); arrays in, an int64 array out.
    """
    if type(sec) is int and type(nanosec) is int:
        return (sec * 1_000_000_000 + nanosec - STAMP_EPOCH_NS + 500_000) // 1_000_000
    ns = np.asarray(sec, dtype=np.int64) * 1_000_000_000 + np.asarray(nanosec, dtype=np.int64) - STAMP_EPOCH_NS
    return (ns + 500_000) // 1_000_000


def yaw_quaternion(psi: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The quaternion ``(x, y, z, w)`` of a rotation by ``psi`` (rad) about the z axis."""
    half = 0.5 * np.asarray(psi, dtype=float)
    zero = np.zeros_like(half)
    return zero, zero.copy(), np.sin(half), np.cos(half)


def quaternion_yaw(x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike) -> FloatArray:
    """The yaw (rad, in (-pi, pi]) of a quaternion; any roll/pitch is ignored.

    ValueError for a non-finite or (near) zero-norm quaternion, which encodes no orientation.
    Python floats in, a float out (the node's per-message path, no numpy); arrays in, an array out.
    """
    if type(x) is float and type(y) is float and type(z) is float and type(w) is float:
        norm2 = x * x + y * y + z * z + w * w
        if not (math.isfinite(norm2) and norm2 >= 1e-12):
            raise ValueError(f"orientation quaternion must be finite and non-zero, got ({x}, {y}, {z}, {w})")
        return math.atan2(2.0 * (w * z + x * y), norm2 - 2.0 * (y * y + z * z))
    x, y, z, w = (np.asarray(a, dtype=float) for a in (x, y, z, w))
    norm2 = x * x + y * y + z * z + w * w
    if not np.all(np.isfinite(norm2)) or np.any(norm2 < 1e-12):
        raise ValueError("orientation quaternion must be finite and non-zero")
    return np.arctan2(2.0 * (w * z + x * y), norm2 - 2.0 * (y * y + z * z))


def body_velocity(vx: ArrayLike, vy: ArrayLike, psi: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``(forward, lateral)`` velocity in the body frame of world-frame ``(vx, vy)`` and yaw ``psi``."""
    vx, vy, psi = (np.asarray(a, dtype=float) for a in (vx, vy, psi))
    c, s = np.cos(psi), np.sin(psi)
    return c * vx + s * vy, -s * vx + c * vy


def world_velocity(forward: ArrayLike, lateral: ArrayLike, psi: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """World-frame ``(vx, vy)`` of a body-frame ``(forward, lateral)`` velocity and yaw ``psi``."""
    forward, lateral, psi = (np.asarray(a, dtype=float) for a in (forward, lateral, psi))
    c, s = np.cos(psi), np.sin(psi)
    return c * forward - s * lateral, s * forward + c * lateral


# -- reading an observation ---------------------------------------------------------------------


@dataclass(frozen=True)
class ObjectState:
    """One observation of a tracked object (map frame, metres, radians, m/s; speed nan = unknown).

    ``frame_id`` is the frame its message named (the consumer checks it against the map frame).
    """

    object_id: str
    t_ms: int
    x: float
    y: float
    heading: float
    speed: float = math.nan
    frame_id: str = MAP_FRAME


class InputError(ValueError):
    """A message that encodes no observation; ``reason`` is its key in the node's diagnostics."""

    def __init__(self, reason: str, detail: str) -> None:
        """``reason``: a diagnostics key such as ``non_finite_pose``; ``detail``: what was wrong."""
        super().__init__(detail)
        self.reason = reason


class OdometryFields(NamedTuple):
    """The fields of a ``nav_msgs/msg/Odometry`` the predictor reads (twist: body frame)."""

    sec: int
    nanosec: int
    frame_id: str
    child_frame_id: str
    x: float
    y: float
    qx: float
    qy: float
    qz: float
    qw: float
    vx: float
    vy: float


class PoseFields(NamedTuple):
    """The fields of a ``geometry_msgs/msg/PoseStamped`` the predictor reads."""

    sec: int
    nanosec: int
    frame_id: str
    x: float
    y: float
    qx: float
    qy: float
    qz: float
    qw: float


def odometry_fields_of(msg: object) -> OdometryFields:
    """:class:`OdometryFields` of an Odometry message object (rclpy's or rosbags', same attribute names)."""
    h, pose, lin = msg.header, msg.pose.pose, msg.twist.twist.linear  # type: ignore[attr-defined]
    pos, q = pose.position, pose.orientation
    return OdometryFields(h.stamp.sec, h.stamp.nanosec, h.frame_id, msg.child_frame_id,  # type: ignore[attr-defined]
                          pos.x, pos.y, q.x, q.y, q.z, q.w, lin.x, lin.y)


def pose_fields_of(msg: object) -> PoseFields:
    """:class:`PoseFields` of a PoseStamped message object."""
    h, pos, q = msg.header, msg.pose.position, msg.pose.orientation  # type: ignore[attr-defined]
    return PoseFields(h.stamp.sec, h.stamp.nanosec, h.frame_id, pos.x, pos.y, q.x, q.y, q.z, q.w)


def observed_state(fields: OdometryFields | PoseFields, object_id: str) -> ObjectState:
    """The observation of object ``object_id`` in a message's fields: the one decoder of every input.

    Stamp by :func:`stamp_ms`, heading by :func:`quaternion_yaw`; an odometry's speed is the norm of
    its (body-frame) linear twist, the same in any frame; a pose has none (nan: the predictor
    differentiates positions).  :class:`InputError` for a quaternion that encodes no orientation
    (``non_finite_pose``) or a non-finite twist (``non_finite_twist``); the values themselves
    (finite, on the map, stamp) are checked by the consumer.
    """
    f = fields
    try:
        heading = quaternion_yaw(float(f.qx), float(f.qy), float(f.qz), float(f.qw))
    except ValueError as exc:
        raise InputError("non_finite_pose", f"object {object_id}: {exc}") from None
    speed = math.nan
    if isinstance(f, OdometryFields):
        vx, vy = float(f.vx), float(f.vy)
        if not (math.isfinite(vx) and math.isfinite(vy)):
            raise InputError("non_finite_twist", f"object {object_id}: linear twist ({vx}, {vy})")
        speed = math.hypot(vx, vy)
    return ObjectState(object_id, stamp_ms(int(f.sec), int(f.nanosec)), float(f.x), float(f.y), heading, speed,
                       f.frame_id)
