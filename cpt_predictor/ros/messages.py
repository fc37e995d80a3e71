"""Tracked-object messages: track-file rows -> ``nav_msgs/Odometry`` / ``geometry_msgs/PoseStamped`` and back.

The conventions (topics, frames, time base, body-frame twist) are those of
:mod:`cpt_predictor.formats.track_messages`; this module only fills and reads the rclpy message objects.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from numpy.typing import ArrayLike

from cpt_predictor.formats.track_messages import (
    MAP_FRAME,
    ObjectState,
    body_velocity,
    child_frame_id,
    observed_state,
    odometry_fields_of,
    pose_fields_of,
    stamp_sec_nanosec,
    track_id_from_child_frame,
    world_velocity,
    yaw_quaternion,
)


@dataclass(frozen=True)
class TrackState:
    """One observation of a tracked object, in track-file units (map frame, m, m/s, rad, ms).

    ``vx``/``vy`` are ``None`` for a pose (which has no velocity).  ``frame_id`` is the message
    header's frame, for the consumer to check against the map frame.
    """

    track_id: int
    timestamp_ms: int
    x: float
    y: float
    psi_rad: float
    vx: float | None
    vy: float | None
    frame_id: str


def odometry_messages(
    track_id: ArrayLike, t_ns: ArrayLike, x: ArrayLike, y: ArrayLike, psi: ArrayLike, vx: ArrayLike, vy: ArrayLike
) -> Iterator[Odometry]:
    """The ``odometry``-style messages of track rows given as equal-length columns, in that order.

    The world-frame velocity is rotated into the body frame
    (:func:`~cpt_predictor.formats.track_messages.body_velocity`); the conversions are vectorized, only
    the message filling loops.
    """
    sec, nsec = stamp_sec_nanosec(t_ns)
    _, _, qz, qw = yaw_quaternion(psi)
    forward, lateral = body_velocity(vx, vy, psi)
    frames = [child_frame_id(i) for i in np.asarray(track_id).tolist()]
    columns = (sec.tolist(), nsec.tolist(), np.asarray(x, float).tolist(), np.asarray(y, float).tolist())
    for frame, s, ns, px, py, z, w, f, lat in zip(
        frames, *columns, qz.tolist(), qw.tolist(), forward.tolist(), lateral.tolist(), strict=True
    ):
        msg = Odometry()
        msg.header.stamp.sec = s
        msg.header.stamp.nanosec = ns
        msg.header.frame_id = MAP_FRAME
        msg.child_frame_id = frame
        pose = msg.pose.pose
        pose.position.x = px
        pose.position.y = py
        pose.orientation.z = z
        pose.orientation.w = w
        msg.twist.twist.linear.x = f
        msg.twist.twist.linear.y = lat
        yield msg


def pose_messages(t_ns: ArrayLike, x: ArrayLike, y: ArrayLike, psi: ArrayLike) -> Iterator[PoseStamped]:
    """The ``pose``-style messages of track rows (their topics name the tracks), in order."""
    sec, nsec = stamp_sec_nanosec(t_ns)
    _, _, qz, qw = yaw_quaternion(psi)
    columns = (sec.tolist(), nsec.tolist(), np.asarray(x, float).tolist(), np.asarray(y, float).tolist())
    for s, ns, px, py, z, w in zip(*columns, qz.tolist(), qw.tolist(), strict=True):
        msg = PoseStamped()
        msg.header.stamp.sec = s
        msg.header.stamp.nanosec = ns
        msg.header.frame_id = MAP_FRAME
        msg.pose.position.x = px
        msg.pose.position.y = py
        msg.pose.orientation.z = z
        msg.pose.orientation.w = w
        yield msg


def tracked_objects_messages(
    track_id: ArrayLike, t_ns: ArrayLike, x: ArrayLike, y: ArrayLike, psi: ArrayLike, vx: ArrayLike, vy: ArrayLike
) -> Iterator[tuple[int, object]]:
    """The ``autoware``-style messages of track rows sorted by time: one ``TrackedObjects`` per stamp, as (ns, msg).

    Object id: the track id as a 16-byte big-endian UUID (:func:`~cpt_predictor.formats.autoware.uuid_hex`
    gives back its 32 hex characters); class CAR with probability 1; orientation available; the twist
    is the speed along the heading (the body frame's x).  Needs the vendored ``autoware_perception_msgs``.
    """
    from autoware_perception_msgs.msg import ObjectClassification, TrackedObject, TrackedObjects

    t_ns = np.asarray(t_ns, dtype=np.int64)
    sec, nsec = stamp_sec_nanosec(t_ns)
    _, _, qz, qw = yaw_quaternion(psi)
    speed = np.hypot(np.asarray(vx, float), np.asarray(vy, float))
    cols = (np.asarray(track_id).tolist(), np.asarray(x, float).tolist(), np.asarray(y, float).tolist(),
            qz.tolist(), qw.tolist(), speed.tolist())
    msg, current = None, None
    for i, (tid, px, py, z, w, v) in enumerate(zip(*cols, strict=True)):
        if t_ns[i] != current:
            if msg is not None:
                yield int(current), msg
            current = t_ns[i]
            msg = TrackedObjects()
            msg.header.frame_id = MAP_FRAME
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec[i]), int(nsec[i])
        o = TrackedObject()
        o.object_id.uuid = list(int(tid).to_bytes(16, "big"))
        o.existence_probability = 1.0
        o.classification = [ObjectClassification(label=ObjectClassification.CAR, probability=1.0)]
        k = o.kinematics
        k.pose_with_covariance.pose.position.x, k.pose_with_covariance.pose.position.y = px, py
        k.pose_with_covariance.pose.orientation.z, k.pose_with_covariance.pose.orientation.w = z, w
        k.twist_with_covariance.twist.linear.x = v
        k.orientation_availability = k.AVAILABLE
        msg.objects.append(o)
    if msg is not None:
        yield int(current), msg


def odometry_message(track_id: int, t_ns: int, x: float, y: float, psi: float, vx: float, vy: float) -> Odometry:
    """The ``odometry``-style message of one observation."""
    return next(odometry_messages([track_id], [t_ns], [x], [y], [psi], [vx], [vy]))


def pose_message(t_ns: int, x: float, y: float, psi: float) -> PoseStamped:
    """The ``pose``-style message of one observation."""
    return next(pose_messages([t_ns], [x], [y], [psi]))


def _checked(state: ObjectState) -> ObjectState:
    """``state`` if its position is finite (the tools read recordings: a bad value is an error there)."""
    for name, value in (("pose.position.x", state.x), ("pose.position.y", state.y)):
        if not math.isfinite(value):
            raise ValueError(f"{name} is not finite: {value}")
    return state


def state_from_odometry(msg: Odometry) -> TrackState:
    """The observation in an ``odometry``-style message, read by the one decoder the node uses
    (:func:`~cpt_predictor.formats.track_messages.observed_state`), with the world-frame velocity.

    ValueError (naming the field) for a ``child_frame_id`` that is not a track id, a non-finite
    position or velocity, or a zero/non-finite orientation quaternion.
    """
    track_id = track_id_from_child_frame(msg.child_frame_id)
    fields = odometry_fields_of(msg)
    for name, value in (("twist.twist.linear.x", fields.vx), ("twist.twist.linear.y", fields.vy)):
        if not math.isfinite(value):
            raise ValueError(f"{name} is not finite: {value}")
    st = _checked(observed_state(fields, str(track_id)))
    vx, vy = world_velocity(fields.vx, fields.vy, st.heading)
    return TrackState(track_id, st.t_ms, st.x, st.y, st.heading, float(vx), float(vy), st.frame_id)


def state_from_pose(msg: PoseStamped, track_id: int) -> TrackState:
    """The observation in a ``pose``-style message of track ``track_id`` (no velocity)."""
    st = _checked(observed_state(pose_fields_of(msg), str(track_id)))
    return TrackState(int(track_id), st.t_ms, st.x, st.y, st.heading, None, None, st.frame_id)
