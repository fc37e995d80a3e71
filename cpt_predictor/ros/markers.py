"""The node's RViz markers (``~/markers``): conflict points, each pair's P(pass) and its target's modes.

Per frame, one ``visualization_msgs/MarkerArray`` built from the frame's prediction rows
(:func:`~cpt_predictor.formats.prediction_rows.prediction_rows`):

* ``conflict_points``: a sphere at each zone's conflict point, its id as text;
* ``p_pass``: above each pair's target, ``T vs I: P(pass)=...`` (with the ego as the interacting
  vehicle also the conditional P(pass) if it yields / continues), green for pass, red for yield,
  grey where the ego's own decision is not predicted;
* ``modes``: the target's passing (green) and yielding (red) trajectories as line strips, as opaque
  as their probability.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from geometry_msgs.msg import Point
from rclpy.duration import Duration
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.scene.conflicts import ConflictZone


def prediction_markers(stamp_ms: int, rows: Sequence[Mapping[str, Any]], states: Mapping[str, ObjectState],
                       zones: Sequence[ConflictZone], frame_id: str, lifetime_s: float) -> MarkerArray:
    """The markers of one frame: its zones, and per row (``states``: the frame's objects) its P(pass) and modes."""
    arr = MarkerArray()
    sec, msec = divmod(stamp_ms, 1000)
    lifetime = Duration(seconds=lifetime_s).to_msg()
    for i, zone in enumerate(zones):
        m = Marker(ns="conflict_points", id=i, type=Marker.SPHERE, action=Marker.ADD, lifetime=lifetime)
        m.header.frame_id = frame_id
        m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(msec) * 1_000_000
        m.pose.position = Point(x=float(zone.point[0]), y=float(zone.point[1]), z=0.0)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 1.5
        m.color = ColorRGBA(r=1.0, g=0.8, b=0.0, a=0.8)
        m.text = zone.id
        arr.markers.append(m)
    for i, row in enumerate(rows):
        st = states.get(str(row["target_id"]))
        if st is None:
            continue
        m = Marker(ns="p_pass", id=i, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD, lifetime=lifetime)
        m.header.frame_id = frame_id
        m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(msec) * 1_000_000
        m.pose.position = Point(x=st.x, y=st.y, z=2.0)
        m.pose.orientation.w = 1.0
        m.scale.z = 1.5
        pp = float(row["p_pass"])
        # green: pass, red: yield, grey: the ego's own decision (not predicted)
        m.color = (ColorRGBA(r=1.0 - pp, g=pp, b=0.0, a=1.0) if math.isfinite(pp)
                   else ColorRGBA(r=0.5, g=0.5, b=0.5, a=1.0))
        m.text = f"{row['target_id']} vs {row['interacting_id']}: P(pass)={pp:.2f}"
        if "p_pass_if_ego_yields" in row:  # what the planner asks: P(pass) if the ego yields / continues
            m.text += (f" (ego yields: {row['p_pass_if_ego_yields']:.2f}, continues: "
                       f"{row['p_pass_if_ego_continues']:.2f})")
        arr.markers.append(m)
        for j, mode in enumerate(row.get("modes", [])):
            line = Marker(ns="modes", id=2 * i + j, type=Marker.LINE_STRIP, action=Marker.ADD, lifetime=lifetime)
            line.header = m.header
            line.pose.orientation.w = 1.0
            line.scale.x = 0.3
            green = mode.decision == "pass"  # green: the passing trajectory, red: the yielding one
            line.color = ColorRGBA(r=0.0 if green else 1.0, g=1.0 if green else 0.0, b=0.0,
                                   a=float(max(0.1, mode.probability)))
            line.points = [Point(x=x, y=y, z=0.5) for x, y in zip(mode.x.tolist(), mode.y.tolist(), strict=True)]
            arr.markers.append(line)
    return arr
