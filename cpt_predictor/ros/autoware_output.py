"""Autoware's output: ``autoware_perception_msgs/msg/PredictedObjects``, one object per predicted target.

Each target's two modes (:mod:`cpt_predictor.formats.modes`) become its ``predicted_paths`` with the
model's probabilities as ``confidence``.  A target in several pairs (several interacting vehicles)
takes the modes of the pair whose interacting vehicle arrives first (smallest ``ttc_interacting``):
the one its decision is about now.  The object id is the target's UUID when its id is one (32 hex
characters, Autoware's input); any other id maps to a stable name-based UUID (uuid5).  The class is
not known here (the predictor keeps none): CAR with probability 1; the shape is left unset.
"""

from __future__ import annotations

import math
import re
import uuid
from collections.abc import Mapping
from typing import Any

from cpt_predictor.formats.track_messages import ObjectState

_HEX = re.compile(r"^[0-9a-f]{32}$")
#: Namespace of the name-based UUIDs of ids that are not UUIDs.
_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, "https://github.com/cpt_predictor/object_id")


def object_uuid(object_id: str) -> bytes:
    """The 16 bytes of an object's UUID: its id decoded if it is 32 hex characters, else uuid5 of the id."""
    text = str(object_id)
    return bytes.fromhex(text) if _HEX.match(text) else uuid.uuid5(_NAMESPACE, text).bytes


def _first_arrival(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per target id: its row (with modes) whose interacting vehicle arrives first (smallest finite TTC)."""

    def ttc(row: dict[str, Any]) -> float:
        t = row.get("ttc_interacting")
        return t if isinstance(t, float) and math.isfinite(t) else math.inf

    best: dict[str, dict[str, Any]] = {}
    for row in rows:
        tid = str(row["target_id"])
        if row.get("modes") and (tid not in best or ttc(row) < ttc(best[tid])):
            best[tid] = row
    return best


class AutowarePredictedObjects:
    """A publisher of PredictedObjects, or a no-op when the vendored package is missing."""

    def __init__(self, publisher: Any, msgs: Any = None) -> None:
        """Use :meth:`create`."""
        self.publisher, self._msgs = publisher, msgs

    @classmethod
    def create(cls, node: Any, topic: str) -> AutowarePredictedObjects:
        """The output of ``node`` on ``topic`` (a warning and a no-op without autoware_perception_msgs)."""
        try:
            import autoware_perception_msgs.msg as msgs
        except ImportError as exc:
            node.get_logger().warning(f"autoware_perception_msgs is not importable ({exc}): no PredictedObjects")
            return cls(None)
        return cls(node.create_publisher(msgs.PredictedObjects, topic, 10), msgs)

    def message(self, stamp_ms: int, rows: list[dict[str, Any]], states: Mapping[str, ObjectState],
                frame_id: str) -> Any:
        """The PredictedObjects of one frame."""
        from geometry_msgs.msg import Pose

        m = self._msgs
        out = m.PredictedObjects()
        out.header.frame_id = frame_id
        out.header.stamp.sec, ms = divmod(int(stamp_ms), 1000)
        out.header.stamp.nanosec = ms * 1_000_000
        for tid, row in sorted(_first_arrival(rows).items()):
            obj = m.PredictedObject()
            obj.object_id.uuid = list(object_uuid(tid))
            obj.existence_probability = 1.0
            obj.classification = [m.ObjectClassification(label=m.ObjectClassification.CAR, probability=1.0)]
            st = states.get(tid)
            k = obj.kinematics
            if st is not None:
                pose = k.initial_pose_with_covariance.pose
                pose.position.x, pose.position.y = st.x, st.y
                pose.orientation.z, pose.orientation.w = math.sin(st.heading / 2), math.cos(st.heading / 2)
                if math.isfinite(st.speed):
                    k.initial_twist_with_covariance.twist.linear.x = st.speed
            for mode in row["modes"]:
                path = m.PredictedPath()
                path.confidence = float(mode.probability)
                sec, frac = divmod(mode.dt, 1.0)
                path.time_step.sec, path.time_step.nanosec = int(sec), int(round(frac * 1e9))
                for x, y, h in zip(mode.x, mode.y, mode.heading, strict=True):
                    p = Pose()
                    p.position.x, p.position.y = x, y
                    p.orientation.z, p.orientation.w = math.sin(h / 2), math.cos(h / 2)
                    path.path.append(p)
                k.predicted_paths.append(path)
            out.objects.append(obj)
        return out

    def publish(self, stamp_ms: int, rows: list[dict[str, Any]], states: Mapping[str, ObjectState],
                frame_id: str) -> None:
        """Publish one frame's PredictedObjects (nothing without the package)."""
        if self.publisher is not None and self.publisher.get_subscription_count() > 0:  # built for a listener only
            self.publisher.publish(self.message(stamp_ms, rows, states, frame_id))
