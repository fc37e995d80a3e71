"""Tracked-object messages: track-file rows -> ``nav_msgs/Odometry`` / ``geometry_msgs/PoseStamped`` /
Autoware's ``TrackedObjects`` (what ``bag`` writes and the tests publish).

The conventions (topics, frames, time base, body-frame twist) are those of
:mod:`cpt_predictor.formats.track_messages`; this module only fills and reads the rclpy message objects.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from numpy.typing import ArrayLike

from cpt_predictor.formats.track_messages import (
    MAP_FRAME,
    body_velocity,
    child_frame_id,
    stamp_sec_nanosec,
    yaw_quaternion,
)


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
