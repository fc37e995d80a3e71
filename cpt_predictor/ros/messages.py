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
    body_velocity,
    child_frame_id,
    quaternion_yaw,
    stamp_ms,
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


def odometry_message(track_id: int, t_ns: int, x: float, y: float, psi: float, vx: float, vy: float) -> Odometry:
    """The ``odometry``-style message of one observation."""
    return next(odometry_messages([track_id], [t_ns], [x], [y], [psi], [vx], [vy]))


def pose_message(t_ns: int, x: float, y: float, psi: float) -> PoseStamped:
    """The ``pose``-style message of one observation."""
    return next(pose_messages([t_ns], [x], [y], [psi]))


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} is not finite: {value}")
    return value


def _position_yaw(pose) -> tuple[float, float, float]:  # geometry_msgs/Pose
    p, q = pose.position, pose.orientation
    x = _finite("pose.position.x", p.x)
    y = _finite("pose.position.y", p.y)
    psi = float(quaternion_yaw(q.x, q.y, q.z, q.w))
    return x, y, psi


def state_from_odometry(msg: Odometry) -> TrackState:
    """The observation in an ``odometry``-style message.

    ValueError (naming the field) for a ``child_frame_id`` that is not a track id, a non-finite
    position or velocity, or a zero/non-finite orientation quaternion.
    """
    track_id = track_id_from_child_frame(msg.child_frame_id)
    x, y, psi = _position_yaw(msg.pose.pose)
    lin = msg.twist.twist.linear
    forward = _finite("twist.twist.linear.x", lin.x)
    lateral = _finite("twist.twist.linear.y", lin.y)
    vx, vy = world_velocity(forward, lateral, psi)
    t = int(stamp_ms(msg.header.stamp.sec, msg.header.stamp.nanosec))
    return TrackState(track_id, t, x, y, psi, float(vx), float(vy), msg.header.frame_id)


def state_from_pose(msg: PoseStamped, track_id: int) -> TrackState:
    """The observation in a ``pose``-style message of track ``track_id`` (no velocity)."""
    x, y, psi = _position_yaw(msg.pose)
    t = int(stamp_ms(msg.header.stamp.sec, msg.header.stamp.nanosec))
    return TrackState(int(track_id), t, x, y, psi, None, None, msg.header.frame_id)
