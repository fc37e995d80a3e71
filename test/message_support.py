"""Tracked-object messages back to track-file rows, and single messages: what the message and bag tests read.

The package writes messages (:mod:`cpt_predictor.ros.messages`) and the node reads them through
:func:`~cpt_predictor.formats.track_messages.observed_state`; these read them back with the same decoder,
in track-file units, to check a bag or a message against the rows it came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

from cpt_predictor.formats.track_messages import (
    ObjectState,
    observed_state,
    odometry_fields_of,
    pose_fields_of,
    track_id_from_child_frame,
    world_velocity,
)
from cpt_predictor.ros.messages import pose_messages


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
