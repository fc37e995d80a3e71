"""Autoware's output: ``autoware_perception_msgs/msg/PredictedObjects`` with every tracked object of the frame.

A planner plans around what ``PredictedObjects`` contains, so every object of the frame is in it
(as in Autoware's ``map_based_prediction``), not only the targets the model predicts:

* **the targets** of the frame's pairs: their two modes (:mod:`cpt_predictor.formats.modes`) as
  ``predicted_paths``, the model's probabilities as ``confidence``. A target in several pairs (several
  interacting vehicles) takes the modes of the pair whose interacting vehicle arrives first (smallest
  ``ttc_interacting``): the one its decision is about now;
* **every other object**: one path of confidence 1 over the modes' horizon and step, along its path
  at constant speed (:mod:`cpt_predictor.online.object_paths`).

Classification, shape, existence probability and the initial kinematics (pose, twist, acceleration
with their covariances) are the input's: in style ``autoware`` each ``TrackedObject`` as it came
(pedestrians and other skipped classes included, with their constant-speed path); the ``odometry``
and ``pose`` styles carry no class or shape: ``CAR`` with probability 1, the shape left unset
(zero dimensions). Object ids: the target's UUID when its id is one (32 hex characters, Autoware's
input); any other id maps to a stable name-based UUID (uuid5). In the companion mode
(``autoware_predicted``) the upstream message is republished with every object as it came except
the targets, whose paths are replaced by the modes (:func:`companion_message`; docs/architecture.md
argues replacing against re-weighting).

The message is written as CDR bytes (:mod:`cpt_predictor.formats.predicted_objects_cdr`, a few ms at
200 objects where building rclpy messages costs 60-150 ms) and published raw. No rclpy import at
module level: the builders are plain functions (``test/test_autoware_output.py``).
"""

from __future__ import annotations

import functools
import math
import re
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from cpt_predictor.formats.autoware import CAR
from cpt_predictor.formats.modes import ModeOutput
from cpt_predictor.formats.predicted_objects_cdr import (
    ObjectRecord,
    PathRecord,
    PredictedObjectsRecord,
    encode,
)
from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.online.object_paths import constant_speed_paths
from cpt_predictor.scene.reference_path import ReferencePath

_HEX = re.compile(r"^[0-9a-f]{32}$")
#: Frames' input messages kept for PredictedObjects at most (frames not yet published).
MAX_FRAME_INPUTS = 200
#: Namespace of the name-based UUIDs of ids that are not UUIDs.
_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, "https://github.com/cpt_predictor/object_id")


@functools.lru_cache(maxsize=8192)  # an object keeps its id frame after frame: its UUID is made once (uuid5: ~15 us)
def object_uuid(object_id: str) -> bytes:
    """The 16 bytes of an object's UUID: its id decoded if it is 32 hex characters, else uuid5 of the id."""
    text = str(object_id)
    return bytes.fromhex(text) if _HEX.match(text) else uuid.uuid5(_NAMESPACE, text).bytes


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


#: The covariances, acceleration and dimensions of an object known by its observation only: zeros, shared by every
#: record (read-only).
_ZEROS_36, _ZEROS_6, _ZEROS_3 = _read_only(np.zeros(36)), _read_only(np.zeros(6)), _read_only(np.zeros(3))
_NO_FOOTPRINT = _read_only(np.zeros((0, 3), dtype=np.float32))


def first_arrival(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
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


def _quaternion(yaw: float) -> tuple[float, float]:
    return math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def record_of_state(state: ObjectState) -> ObjectRecord:
    """An object known by its observation only (styles odometry, pose): CAR, its pose and speed, no shape."""
    qz, qw = _quaternion(state.heading)
    speed = state.speed if math.isfinite(state.speed) else 0.0
    return ObjectRecord(uuid=object_uuid(state.object_id), classification=[(CAR, 1.0)],
                        pose=np.array([state.x, state.y, 0.0, 0.0, 0.0, qz, qw]),
                        pose_covariance=_ZEROS_36, twist=np.array([speed, 0.0, 0.0, 0.0, 0.0, 0.0]),
                        twist_covariance=_ZEROS_36, accel=_ZEROS_6, accel_covariance=_ZEROS_36,
                        footprint=_NO_FOOTPRINT, dimensions=_ZEROS_3)


def record_of_tracked(obj: Any) -> ObjectRecord:
    """A ``TrackedObject`` (rclpy's or rosbags', same field names) as the object to publish, without paths."""
    kin = obj.kinematics
    pwc, twc, awc = kin.pose_with_covariance, kin.twist_with_covariance, kin.acceleration_with_covariance
    p, q = pwc.pose.position, pwc.pose.orientation
    tl, ta = twc.twist.linear, twc.twist.angular
    al, aa = awc.accel.linear, awc.accel.angular
    shape = obj.shape
    footprint = np.array([[pt.x, pt.y, pt.z] for pt in shape.footprint.points], dtype=np.float32).reshape(-1, 3)
    return ObjectRecord(
        uuid=bytes(bytearray(obj.object_id.uuid)), existence_probability=float(obj.existence_probability),
        classification=[(int(c.label), float(c.probability)) for c in obj.classification],
        pose=np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=float),
        pose_covariance=np.asarray(pwc.covariance, dtype=float),
        twist=np.array([tl.x, tl.y, tl.z, ta.x, ta.y, ta.z], dtype=float),
        twist_covariance=np.asarray(twc.covariance, dtype=float),
        accel=np.array([al.x, al.y, al.z, aa.x, aa.y, aa.z], dtype=float),
        accel_covariance=np.asarray(awc.covariance, dtype=float),
        shape_type=int(shape.type), footprint=footprint,
        dimensions=np.array([shape.dimensions.x, shape.dimensions.y, shape.dimensions.z], dtype=float))


def state_of_record(record: ObjectRecord, t_ms: int = 0) -> ObjectState:
    """The position, heading (the orientation's yaw) and speed (body-frame linear twist's norm) of a record."""
    x, y, _, qx, qy, qz, qw = (float(v) for v in record.pose)
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return ObjectState(record.uuid.hex(), t_ms, x, y, yaw, math.hypot(float(record.twist[0]), float(record.twist[1])))


def _duration(dt: float) -> tuple[int, int]:
    sec, frac = divmod(dt, 1.0)
    return int(sec), int(round(frac * 1e9))


def mode_paths(row: Mapping[str, Any], z: float = 0.0) -> list[PathRecord]:
    """A target's modes as ``PredictedPath`` records (confidence: the mode's probability)."""
    out = []
    for mode in row["modes"]:
        h = np.asarray(mode.heading, dtype=float)
        poses = np.column_stack([mode.x, mode.y, np.full(len(h), z), np.zeros(len(h)), np.zeros(len(h)),
                                 np.sin(h / 2.0), np.cos(h / 2.0)])
        out.append(PathRecord(poses, _duration(mode.dt), float(mode.probability)))
    return out


def with_paths(records: Sequence[ObjectRecord], states: Sequence[ObjectState], rows: list[dict[str, Any]],
               paths: Sequence[ReferencePath], times: np.ndarray, dt: float) -> list[ObjectRecord]:
    """``records`` (made for this frame: their ``paths`` are set in place) with their predicted paths: a target's
    (``states[i].object_id`` in ``rows``) its modes, every other one its constant-speed path."""
    targets = first_arrival(rows)
    rest = []
    for i, (rec, st) in enumerate(zip(records, states, strict=True)):
        row = targets.get(st.object_id)
        if row is not None:
            rec.paths = mode_paths(row, float(rec.pose[2]))
        else:
            rest.append(i)
    if rest:
        xy, heading = constant_speed_paths([states[i] for i in rest], paths, times)
        n, k = heading.shape
        poses = np.zeros((n, k, 7))  # x, y, z, qx, qy, qz, qw of every step of every object, at once
        poses[:, :, :2] = xy
        poses[:, :, 2] = np.array([float(records[i].pose[2]) for i in rest])[:, None]
        poses[:, :, 5], poses[:, :, 6] = np.sin(heading / 2.0), np.cos(heading / 2.0)
        step = _duration(dt)
        for j, i in enumerate(rest):
            records[i].paths = [PathRecord(poses[j], step, 1.0)]
    return list(records)


def companion_message(upstream: PredictedObjectsRecord, rows: list[dict[str, Any]]) -> PredictedObjectsRecord:
    """The upstream message with the targets' paths replaced by their modes, every other object as it came."""
    targets = first_arrival(rows)
    objects = []
    for rec in upstream.objects:
        row = targets.get(rec.uuid.hex())
        objects.append(rec if row is None else replace(rec, paths=mode_paths(row, float(rec.pose[2]))))
    return replace(upstream, objects=objects)


def stamp_parts(stamp_ms: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp in ms."""
    sec, ms = divmod(int(stamp_ms), 1000)
    return sec, ms * 1_000_000


class FrameObjects:
    """The PredictedObjects of the node's frames, from their rows and input messages (no rclpy).

    A frame's input message (style ``autoware``: the TrackedObjects, or its records from
    :func:`~cpt_predictor.ros.cdr_fast.tracked_objects_records`; ``autoware_predicted``: the upstream
    :class:`~cpt_predictor.formats.predicted_objects_cdr.PredictedObjectsRecord`) is kept by stamp until its frame
    is published (:meth:`keep`, :meth:`take`; at most :data:`MAX_FRAME_INPUTS`, the oldest go first); a kept
    message whose frame is never published goes to ``release`` (the companion republishes it as it came: no object
    is ever lost).
    """

    def __init__(self, frame_id: str, ego_id: str, object_paths: Sequence[ReferencePath], mode_output: ModeOutput,
                 companion: bool, release: Callable[[Any], None]) -> None:
        """``object_paths``: the map's reference paths (objects in no pair); ``mode_output``: every object's path
        at the modes' times; ``companion``: style ``autoware_predicted``."""
        self.frame_id, self.ego_id, self.companion = frame_id, ego_id, companion
        self.object_paths, self.mode_output, self.release = object_paths, mode_output, release
        self._inputs: dict[int, Any] = {}

    def keep(self, stamp: int, msg: Any) -> None:
        """Keep a frame's input message until its frame is published (bounded: the oldest go first)."""
        self._inputs[stamp] = msg
        while len(self._inputs) > MAX_FRAME_INPUTS:
            self.release(self._inputs.pop(next(iter(self._inputs))))

    def take(self, stamp: int) -> Any:
        """The input message of the frame at ``stamp`` (None if none); older ones (frames that never came) go."""
        for old in [s for s in self._inputs if s < stamp]:
            self.release(self._inputs.pop(old))
        return self._inputs.pop(stamp, None)

    def message(self, stamp: int, rows: list[dict[str, Any]], states: Mapping[str, ObjectState],
                upstream: Any) -> PredictedObjectsRecord:
        """The frame's PredictedObjects: the companion's (:func:`companion_message`) of an upstream message, else
        every object of the frame with its paths (:func:`with_paths`): the TrackedObjects as they came (``upstream``),
        else the frame's observations; the ego is not an object."""
        if self.companion and upstream is not None:
            return companion_message(upstream, rows)
        if upstream is not None:
            records: list[ObjectRecord] = []
            for obj in upstream.objects:  # records already (the fast path), or the message's objects
                rec = obj if isinstance(obj, ObjectRecord) else record_of_tracked(obj)
                if len(rec.uuid) == 16:  # (an object without a UUID was rejected, bad_object_id)
                    records.append(rec)
            objs = [states.get(r.uuid.hex()) or state_of_record(r, stamp) for r in records]
        else:
            objs = [s for k, s in states.items() if k != self.ego_id]
            records = [record_of_state(s) for s in objs]
        out = self.mode_output
        objects = with_paths(records, objs, rows, self.object_paths, np.arange(1, out.steps + 1) * out.step_s,
                             out.step_s)
        return PredictedObjectsRecord(*stamp_parts(stamp), self.frame_id, objects)


class AutowarePredictedObjects:
    """A raw publisher of PredictedObjects, or a no-op when the vendored package is missing."""

    def __init__(self, publisher: Any) -> None:
        """Use :meth:`create`."""
        self.publisher = publisher

    @classmethod
    def create(cls, node: Any, topic: str) -> AutowarePredictedObjects:
        """The output of ``node`` on ``topic`` (a warning and a no-op without autoware_perception_msgs)."""
        try:
            from autoware_perception_msgs.msg import PredictedObjects
        except ImportError as exc:
            node.get_logger().warning(f"autoware_perception_msgs is not importable ({exc}): no PredictedObjects")
            return cls(None)
        return cls(node.create_publisher(PredictedObjects, topic, 10))

    def wanted(self) -> bool:
        """Whether a message would reach anyone (built for a listener only)."""
        return self.publisher is not None and self.publisher.get_subscription_count() > 0

    def publish(self, message: PredictedObjectsRecord) -> None:
        """Publish one message (its CDR bytes)."""
        if self.publisher is not None:
            self.publisher.publish(encode(message))
