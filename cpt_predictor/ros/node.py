"""``cpt_predictor_node``: the ROS 2 adapter over the predictor core.

Thin by design: messages become :class:`~cpt_predictor.predictor.ObjectState`s, a frame of states
goes through :class:`~cpt_predictor.predictor.Predictor` and
:func:`~cpt_predictor.pair_model.predict_windows` (the code path of ``cpt-predictor predict``),
and the result goes out as JSON, RViz markers and diagnostics.

Inputs (parameter ``input_style``):

* ``odometry``: one ``nav_msgs/Odometry`` topic (``odometry_topic``); ``child_frame_id`` is the
  object's id;
* ``pose``: one topic per object matching ``pose_topic_regex`` (``PoseStamped`` or ``Odometry``,
  discovered at run time, released when the object goes stale).

Header stamps are the time base.  Messages with the same stamp form a frame; a frame is processed
(once, in stamp order) as soon as it can get no more messages: on the one odometry topic when a
later stamp arrives; with per-object topics once every object of the previous frame has reported
this stamp or a later one; in both styles once every object of the previous frame is in it, and
otherwise after ``frame_quiet_ms`` without a message for it (an object that vanished).  A sample
that arrives after its frame was processed is added to the object's history without a prediction
at that stamp (counted as ``late_samples_added``).

Bad input (NaN or infinite poses or twists, zero, duplicate or out-of-order stamps, wrong frame
ids, positions off the map, an empty object id, a wrong message type on an input topic, undecodable
bytes) is rejected with a throttled warning and counted by reason in ``/diagnostics``; predictions
for the other pairs go on.  Time going backwards by more than ``time_jump_ms`` (a looped bag)
clears every history; an object whose own stamps keep their order but lag the others by more
than that (its per-object topic drained late) does not: its samples count as late.
``model_file`` can be set at run time; a file that does not load is rejected
(the set-parameters call fails with the reason) and the old model kept.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import ColorRGBA, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from cpt_predictor.model_file import ModelFile, ModelFileError, default_model_path, load_model
from cpt_predictor.pair_model import PairPrediction, predict_windows
from cpt_predictor.prediction_document import predictions_document
from cpt_predictor.predictor import ObjectState, PredictorConfig
from cpt_predictor.ros.cdr_fast import odometry_fields, pose_stamped_fields
from cpt_predictor.scene.scene import Scene
from cpt_predictor.scene_predictor import predictor_for_zones
from cpt_predictor.track_messages import MAP_FRAME, ODOMETRY_TOPIC, STAMP_EPOCH_NS
from cpt_predictor.utility.solver import warm_up

NODE_NAME = "cpt_predictor"
#: How long (ms of stamps) the node remembers an object's latest stamp after it was last seen.
RECALL_MS = 30_000
#: Per-object topics; group 1 is the object id (``/tracked_objects/track_12/pose`` -> ``12``, the
#: naming of :func:`cpt_predictor.track_messages.pose_topic`; ``/tracked_objects/car7/pose`` -> ``car7``).
DEFAULT_POSE_REGEX = r"^/tracked_objects/(?:track_)?([A-Za-z0-9_]+)/pose$"
#: Seconds between two warnings of the same kind.
WARN_THROTTLE_S = 5.0
#: Period of the timer that processes quiet frames (s).
FLUSH_PERIOD_S = 0.002
#: At most this many queued messages are taken in one subscription callback.
DRAIN_MAX = 5000
#: The fields of a prediction row (:meth:`PairPrediction.row`).
_PREDICTION_FIELDS = tuple(f.name for f in dataclasses.fields(PairPrediction))


def _descriptor(text: str, kind: int, read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, type=kind, read_only=read_only)


def resolve_existing(path: str) -> str:
    """``path`` as given if it exists, else relative to the package's source tree (for config files)."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return str(p)
    here = Path(__file__).resolve().parents[2] / p
    return str(here) if here.exists() else str(p)


class CptPredictorNode(Node):
    """Subscribes to tracked objects, publishes pass/yield predictions for every active pair."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters, load map and model (errors are fatal at start), create the I/O."""
        super().__init__(NODE_NAME, **kwargs)
        S, D, I, B = (ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE,
                      ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_BOOL)
        p = self.declare_parameter
        p("map_file", "", _descriptor("Lanelet2 map (.osm); conflict zones from its RightOfWay rules", S, True))
        p("paths_file", "", _descriptor("optional reference-path YAML instead of the map's rules", S, True))
        p("model_file", "", _descriptor("CPT parameter file (empty: the shipped config/cpt_params.yaml); "
                                        "settable at run time: a bad file is rejected and the old model kept", S))
        p("input_style", "odometry", _descriptor("'odometry' (one topic) or 'pose' (one topic per object)", S, True))
        p("odometry_topic", ODOMETRY_TOPIC, _descriptor("nav_msgs/Odometry input topic (style odometry)", S, True))
        p("pose_topic_regex", DEFAULT_POSE_REGEX,
          _descriptor("per-object topics (input_style pose); group 1 is the object id", S, True))
        p("topic_discovery_period_s", 1.0, _descriptor("how often to look for new per-object topics", D, True))
        p("input_reliability", "best_effort", _descriptor("input QoS reliability: best_effort (sensor data) or "
                                                          "reliable", S, True))
        p("input_depth", 1000, _descriptor("input QoS history depth (messages)", I, True))
        p("frame_id", MAP_FRAME, _descriptor("frame of the input poses; other frames are rejected", S, True))
        p("history_s", 1.0, _descriptor("trailing window of the model (s)", D, True))
        p("dt_s", 0.1, _descriptor("sample period of the window (s)", D, True))
        p("max_target_dist_m", 40.0, _descriptor("targets are active at most this far before the conflict point", D))
        p("max_interacting_dist_m", 60.0, _descriptor("interacting vehicles: at most this far before it", D))
        p("stale_timeout_s", 1.0, _descriptor("objects not seen for this long are forgotten", D, True))
        p("frame_quiet_ms", 10, _descriptor("process a frame when no message for it came for this long", I, True))
        p("time_jump_ms", 1000, _descriptor("stamps this far behind the latest clear all histories", I, True))
        p("off_map_margin_m", 100.0, _descriptor("positions farther than this outside the bounding box of the "
                                                 "map's reference paths are rejected (off the map)", D, True))
        p("publish_markers", True, _descriptor("publish ~/markers for RViz (built only while someone subscribes)", B))
        p("marker_lifetime_s", 0.5, _descriptor("lifetime of the pair markers", D))
        p("diagnostics_period_s", 1.0, _descriptor("period of /diagnostics", D, True))

        gp = self.get_parameter
        self.frame_id = gp("frame_id").value
        map_file = resolve_existing(gp("map_file").value)
        paths_file = gp("paths_file").value
        if not map_file and not paths_file:
            raise ValueError("parameter map_file is empty: give the Lanelet2 map (--ros-args -p map_file:=MAP.osm)")
        self.scene = (Scene.from_yaml(resolve_existing(paths_file), map_path=map_file or None) if paths_file
                      else Scene.from_map(map_file))
        self.model_path = gp("model_file").value or str(default_model_path())
        self.model: ModelFile = load_model(resolve_existing(self.model_path))
        warm_up(self.model.utility)  # load the compiled solver now, not at the first pair (~0.3 s; 8 s uncached)
        dt_ms = int(round(gp("dt_s").value * 1000))
        self.config = PredictorConfig(
            window=int(round(gp("history_s").value / gp("dt_s").value)),
            dt_ms=dt_ms,
            max_target_dist_m=gp("max_target_dist_m").value,
            max_interacting_dist_m=gp("max_interacting_dist_m").value,
            stale_ms=int(gp("stale_timeout_s").value * 1000),
        )
        self.predictor = predictor_for_zones(self.scene.zones, self.config)
        self.quiet_ns = int(gp("frame_quiet_ms").value) * 1_000_000
        self.jump_ms = int(gp("time_jump_ms").value)
        self.map_box = self.scene.bounds(float(gp("off_map_margin_m").value))
        self.marker_lifetime = float(gp("marker_lifetime_s").value)
        self.publish_markers = bool(gp("publish_markers").value)

        # Frame assembly: stamp (ms) -> {object id: state}; wall time of the last message per stamp.
        self.pending: dict[int, dict[str, ObjectState]] = {}
        self.pending_wall: dict[int, int] = {}
        #: Per pending stamp: since when (monotonic ns) the node could have received a message for it
        #: and got none (the last message, or the end of the node's own last processing).
        self.pending_quiet: dict[int, int] = {}
        self._last_tick_ns = time.monotonic_ns()
        self.last_flushed_ms: int | None = None
        #: Objects of the last processed frame: the next frame is complete when all have reported.
        self.expected: set[str] = set()
        #: Latest stamp (ms) each object has sent (pose style: frame completion).
        self.reported_ms: dict[str, int] = {}
        #: Latest stamp (ms) of every object seen within the last RECALL_MS of stamps: tells an object
        #: whose own clock went back (a looped bag) from one whose input merely lags the others.
        self.last_stamp_ms: dict[str, int] = {}
        self.late_added = 0
        self._late_counts: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.cycle_ms: deque[float] = deque(maxlen=1000)
        self.latency_ms: deque[float] = deque(maxlen=1000)
        self.frames = 0
        self.pairs_last = 0
        self.predictions_published = 0
        self._warned: dict[str, float] = {}

        self.pub_predictions = self.create_publisher(String, "~/predictions", 100)
        self.pub_markers = self.create_publisher(MarkerArray, "~/markers", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reload_model", self._on_reload)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        qos = QoSProfile(depth=int(gp("input_depth").value), reliability=qos_profile_sensor_data.reliability,
                         durability=qos_profile_sensor_data.durability, history=qos_profile_sensor_data.history)
        if gp("input_reliability").value == "reliable":
            qos.reliability = ReliabilityPolicy.RELIABLE
        elif gp("input_reliability").value != "best_effort":
            raise ValueError(f"input_reliability must be best_effort or reliable, got "
                             f"{gp('input_reliability').value!r}")
        self.qos = qos
        self._deserialize = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr
        self.style = gp("input_style").value
        #: One in-order input stream (odometry): a later stamp means the earlier frames are complete.
        self.single_stream = self.style == "odometry"
        self.pose_subs: dict[str, Any] = {}
        self.pose_last_seen: dict[str, float] = {}
        self.foreign_types: dict[str, str] = {}
        if self.style == "odometry":
            self.input_topics = [gp("odometry_topic").value]
            self._subscribe(Odometry, self.input_topics[0], self._on_odometry, odometry_fields,
                            self._on_odometry_fields)
        elif self.style == "pose":
            self.pose_regex = re.compile(gp("pose_topic_regex").value)
            if self.pose_regex.groups < 1:
                raise ValueError("pose_topic_regex needs a group for the object id")
            self.input_topics = []
            self.create_timer(float(gp("topic_discovery_period_s").value), self._discover_topics)
        else:
            raise ValueError(f"input_style must be 'odometry' or 'pose', got {self.style!r}")
        # armed only while frames are pending (:meth:`_arm_flush_timer`): idle, a 500 Hz timer would cost
        # the executor a wait-set rebuild per tick
        self._flush_timer = self.create_timer(FLUSH_PERIOD_S, self._flush_quiet_frames)
        self._flush_timer.cancel()
        self._flush_armed = False
        self.create_timer(float(gp("diagnostics_period_s").value), self._publish_diagnostics)
        self.get_logger().info(
            f"{len(self.scene.zones)} conflict zones from {self.scene.source}; model {self.model_path} "
            f"(alpha={self.model.cpt.alpha:.4g}, gamma={self.model.cpt.gamma:.4g}, "
            f"{self.model.cpt.weighting.value}); input {self.style}")

    # -- warnings ---------------------------------------------------------------------------

    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        now = time.monotonic()
        if now - self._warned.get(reason, -math.inf) >= WARN_THROTTLE_S:
            self._warned[reason] = now
            self.get_logger().warning(f"rejected input ({reason}): {detail} "
                                      f"[{self.rejected[reason]} so far; this warning is throttled]")

    # -- input ------------------------------------------------------------------------------

    def _subscribe(self, cls: type, topic: str, on_msg: Any, fast: Any = None, on_fields: Any = None) -> Any:
        """A raw subscription whose callback deserializes (rosbags, fields as in rclpy) and drains the queue.

        Per message, rclpy's executor costs a wait-set rebuild and its deserializer ~70 us; a burst
        of N objects per frame then costs N of each.  Here one callback takes every message already
        queued on the subscription (in order), and rosbags' CDR deserializer is ~3x faster.  With
        ``fast`` (:mod:`cpt_predictor.ros.cdr_fast`: bytes -> the needed fields or None) a message it
        reads goes to ``on_fields`` without building the message (~1.5 us instead of ~13); the
        others to the deserializer and ``on_msg``.
        """
        typename = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
        sub = self.create_subscription(cls, topic, lambda raw: None, self.qos, raw=True)

        def on_raw(raw: bytes) -> None:
            if fast is not None:
                fields = fast(raw)
                if fields is not None:
                    on_fields(fields)
                    return
            try:
                msg = self._deserialize(raw, typename)
            except Exception as exc:  # noqa: BLE001 - bad bytes must never stop the node
                self._reject("malformed_message", f"{topic}: {type(exc).__name__}: {exc}")
                return
            on_msg(msg)

        def callback(raw: bytes) -> None:
            on_raw(raw)
            try:
                with sub.handle:
                    for _ in range(DRAIN_MAX):
                        taken = sub.handle.take_message(sub.msg_type, True)
                        if taken is None:
                            break
                        on_raw(taken[0])
            except Exception as exc:  # noqa: BLE001 - e.g. the subscription was destroyed meanwhile
                self._reject("internal_error", f"{topic}: {type(exc).__name__}: {exc}")

        sub.callback = callback
        return sub

    def _on_odometry(self, msg: Any) -> None:
        oid = msg.child_frame_id
        if not oid:
            self._reject("missing_object_id", "nav_msgs/Odometry with an empty child_frame_id")
            return
        self._on_odometry_of(msg, oid)

    def _on_odometry_fields(self, f: tuple) -> None:
        """:meth:`_on_odometry` of :func:`~cpt_predictor.ros.cdr_fast.odometry_fields`."""
        if not f[3]:
            self._reject("missing_object_id", "nav_msgs/Odometry with an empty child_frame_id")
            return
        self._odometry_sample(f[3], f[0], f[1], f[2], *f[4:])

    def _seen(self, on_msg: Any, msg: Any, oid: str) -> None:
        """A message of a per-object topic: note when the object last sent, then handle it."""
        self.pose_last_seen[oid] = time.monotonic()
        on_msg(msg, oid)

    def _seen_fields(self, sample: Any, f: tuple, skip: int, oid: str) -> None:
        """:meth:`_seen` of the fields of a fast-read message (header fields, then ``f[skip:]``)."""
        self.pose_last_seen[oid] = time.monotonic()
        sample(oid, f[0], f[1], f[2], *f[skip:])

    def _on_pose(self, msg: Any, oid: str) -> None:
        h, pos, q = msg.header, msg.pose.position, msg.pose.orientation
        self._pose_sample(oid, h.stamp.sec, h.stamp.nanosec, h.frame_id, pos.x, pos.y, q.x, q.y, q.z, q.w)

    def _pose_sample(self, oid: str, sec: int, nanosec: int, frame_id: str, x: float, y: float,
                     qx: float, qy: float, qz: float, qw: float) -> None:
        """A pose sample of object ``oid`` (no speed: the predictor estimates it from the positions)."""
        try:
            psi = self._yaw_of(qx, qy, qz, qw)
        except ValueError as exc:
            self._reject("non_finite_pose", f"object {oid}: {exc}")
            return
        self._guarded(sec, nanosec, frame_id, oid, x, y, psi, math.nan)

    def _on_odometry_of(self, msg: Any, oid: str) -> None:
        """An odometry sample of object ``oid``: speed from the (body-frame) linear twist."""
        h, pos, q, lin = msg.header, msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        self._odometry_sample(oid, h.stamp.sec, h.stamp.nanosec, h.frame_id, pos.x, pos.y, q.x, q.y, q.z, q.w,
                              lin.x, lin.y)

    def _odometry_sample(self, oid: str, sec: int, nanosec: int, frame_id: str, x: float, y: float,
                         qx: float, qy: float, qz: float, qw: float, vx: float, vy: float) -> None:
        """An odometry sample of object ``oid``: speed from the (body-frame) linear twist ``(vx, vy)``."""
        try:
            psi = self._yaw_of(qx, qy, qz, qw)
        except ValueError as exc:
            self._reject("non_finite_pose", f"object {oid}: {exc}")
            return
        if not (math.isfinite(vx) and math.isfinite(vy)):
            self._reject("non_finite_twist", f"object {oid}: linear twist ({vx}, {vy})")
            return
        # the speed is |v|, the same in the body frame as in the world frame (no rotation needed)
        self._guarded(sec, nanosec, frame_id, oid, x, y, psi, math.hypot(vx, vy))

    @staticmethod
    def _yaw(q: Any, oid: str) -> float:
        """Yaw of a quaternion message (see :meth:`_yaw_of`)."""
        return CptPredictorNode._yaw_of(q.x, q.y, q.z, q.w)

    @staticmethod
    def _yaw_of(x: float, y: float, z: float, w: float) -> float:
        """Yaw of a quaternion, scalar :func:`cpt_predictor.track_messages.quaternion_yaw` (per message: no numpy)."""
        norm2 = x * x + y * y + z * z + w * w
        if not (math.isfinite(norm2) and norm2 >= 1e-12):
            raise ValueError(f"orientation quaternion must be finite and non-zero, got ({x}, {y}, {z}, {w})")
        return math.atan2(2.0 * (w * z + x * y), norm2 - 2.0 * (y * y + z * z))

    def _guarded(self, sec: int, nanosec: int, frame_id: str, oid: str, x: float, y: float, psi: float,
                 speed: float) -> None:
        try:
            self._on_state(sec, nanosec, frame_id, oid, x, y, psi, speed)
        except Exception as exc:  # noqa: BLE001 - bad input (or a bug) must never stop the node
            self._reject("internal_error", f"object {oid}: {type(exc).__name__}: {exc}")
        if bool(self.pending) != self._flush_armed:
            self._arm_flush_timer()

    def _on_state(self, sec: int, nanosec: int, frame_id: str, oid: str, x: float, y: float, psi: float,
                  speed: float) -> None:
        # :func:`cpt_predictor.track_messages.stamp_ms` in integers (per message: no numpy)
        t_ms = (sec * 1_000_000_000 + nanosec - STAMP_EPOCH_NS + 500_000) // 1_000_000
        own_last = self.last_stamp_ms.get(oid)
        if t_ms > 0 and t_ms > (own_last or 0):
            self.last_stamp_ms[oid] = t_ms
        if t_ms > 0 and t_ms > self.reported_ms.get(oid, 0):
            # the object has reported this stamp (even if the sample is rejected below): per-object
            # input completes a frame once every expected object has reported it or a later one
            self.reported_ms[oid] = t_ms
        if frame_id != self.frame_id:
            self._reject("wrong_frame_id", f"object {oid}: frame_id {frame_id!r}, expected {self.frame_id!r}")
            return
        if not all(math.isfinite(v) for v in (x, y, psi)):
            self._reject("non_finite_pose", f"object {oid}: x={x}, y={y}, yaw={psi}")
            return
        if not (math.isnan(speed) or math.isfinite(speed)):
            self._reject("non_finite_speed", f"object {oid}: speed={speed}")
            return
        x0, y0, x1, y1 = self.map_box
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            self._reject("off_map", f"object {oid}: ({x:.1f}, {y:.1f}) is outside the map's area "
                         f"x {x0:.0f}..{x1:.0f}, y {y0:.0f}..{y1:.0f}")
            return
        if t_ms <= 0:
            self._reject("zero_stamp", f"object {oid}: header stamp is zero (unset)")
            return
        latest = max([self.last_flushed_ms or -math.inf, *self.pending])
        state = ObjectState(oid, t_ms, float(x), float(y), psi, speed)
        # Time jumped back: a stamp far behind the latest from an object whose own stamps went back too,
        # or that has not been seen lately.  An object whose input only lags the others (its topic drained
        # late after a stall) keeps its own order: its samples are late, not a new time line.
        if t_ms < latest - self.jump_ms and (own_last is None or t_ms < own_last - self.jump_ms):
            self.get_logger().warning(f"time jumped back from {latest} ms to {t_ms} ms: clearing all histories")
            self.last_stamp_ms = {oid: t_ms}
            self.pending.clear()
            self.pending_wall.clear()
            self.pending_quiet.clear()
            self.predictor.reset()
            self.last_flushed_ms = None
            self.expected = set()
            self.reported_ms = {oid: t_ms}
            self.rejected["time_jumped_back"] += 1
        elif self.last_flushed_ms is not None and t_ms <= self.last_flushed_ms:
            # Its frame was processed already: keep the sample in the history if it is news for the
            # object (no prediction at that stamp), else it is a duplicate / out-of-order stamp.
            if self.predictor.add_frame([state], self._late_counts) == 1:
                self.late_added += 1
                if t_ms == self.last_flushed_ms:
                    # it belongs to the last processed frame: expect it in the next one too
                    self.expected.add(oid)
            else:
                reason = next(iter(self._late_counts))
                self._late_counts.clear()
                self._reject(reason, f"object {oid}: stamp {t_ms} ms")
            return
        frame = self.pending.setdefault(t_ms, {})
        if oid in frame:
            self._reject("duplicate_stamp", f"object {oid}: two messages with stamp {t_ms} ms")
            return
        frame[oid] = state
        self.pending_wall[t_ms] = self.pending_quiet[t_ms] = time.monotonic_ns()
        self._process_complete_frames(t_ms)

    def _arm_flush_timer(self) -> None:
        """Run the quiet-frame timer while frames are pending, cancel it when none are."""
        if self.pending:
            if not self._flush_armed:
                self._last_tick_ns = time.monotonic_ns()  # its first tick is on time, not late
                self._flush_timer.reset()
                self._flush_armed = True
        elif self._flush_armed:
            self._flush_timer.cancel()
            self._flush_armed = False

    def _process_complete_frames(self, t_ms: int) -> None:
        """Process the pending frames that can get no more messages, oldest first.

        One topic (``odometry``) delivers in order: a later stamp completes every earlier frame.
        Per-object topics (``pose``) are ordered per object only: a frame is complete once every
        object of the previous frame has reported it or a later stamp.  Either way a frame is also
        complete once every object of the previous frame is in it; the rest is left to
        ``frame_quiet_ms`` (objects that vanished).
        """
        if self.single_stream:
            for older in sorted(s for s in self.pending if s < t_ms):
                self._process(older)
        for stamp in sorted(self.pending):
            if not self.expected:
                return
            frame = self.pending[stamp]
            if not (self.expected.issubset(frame)
                    or all(self.reported_ms.get(o, 0) >= stamp for o in self.expected)):
                return
            self._process(stamp)

    def _flush_quiet_frames(self) -> None:
        """Process every frame up to the newest one that got no message for ``frame_quiet_ms``."""
        now = time.monotonic_ns()
        gap, self._last_tick_ns = now - self._last_tick_ns, now
        if not self.pending or gap > 5 * FLUSH_PERIOD_S * 1e9:
            # The timer is late: the process did not run for a while (a busy machine), so messages
            # may be waiting in the queue; let them in before calling any frame quiet.
            self._arm_flush_timer()
            return
        quiet = [s for s, since in self.pending_quiet.items() if now - since >= self.quiet_ns]
        if not quiet:
            return
        newest = max(quiet)
        for stamp in sorted(s for s in self.pending if s <= newest):
            self._process(stamp)
        self._process_complete_frames(newest)
        self._arm_flush_timer()

    def _discover_topics(self) -> None:
        try:
            now = time.monotonic()
            for name, types in self.get_topic_names_and_types():
                m = self.pose_regex.match(name)
                if not m or name in self.pose_subs:
                    continue
                oid = m.group(1)
                if "geometry_msgs/msg/PoseStamped" in types:
                    cls = PoseStamped
                elif "nav_msgs/msg/Odometry" in types:
                    cls = Odometry
                else:
                    if self.foreign_types.get(name) != ",".join(types):
                        self.foreign_types[name] = ",".join(types)
                        self._reject("wrong_message_type", f"{name} carries {types}, expected PoseStamped or Odometry")
                    continue
                on_msg = self._on_pose if cls is PoseStamped else self._on_odometry_of
                fast, sample, skip = ((pose_stamped_fields, self._pose_sample, 3) if cls is PoseStamped
                                      else (odometry_fields, self._odometry_sample, 4))
                self.pose_subs[name] = self._subscribe(
                    cls, name, lambda msg, oid=oid, f=on_msg: self._seen(f, msg, oid), fast,
                    lambda fl, oid=oid, sample=sample, skip=skip: self._seen_fields(sample, fl, skip, oid))
                self.input_topics.append(name)
            # Release a topic whose publishers are gone, or whose object has sent and then been silent
            # for a while (a track that ended; if its publisher stays, the next round subscribes again
            # and keeps the subscription until the object sends and goes silent once more).  A topic
            # that has not sent yet is kept: its object may appear later in the recording.
            release_s = max(self.config.stale_ms / 1000.0, 2.0) * 5
            for name in list(self.pose_subs):
                oid = self.pose_regex.match(name).group(1)
                seen = self.pose_last_seen.get(oid)
                if self.count_publishers(name) == 0 or (seen is not None and now - seen > release_s):
                    self.destroy_subscription(self.pose_subs.pop(name))
                    self.input_topics.remove(name)
                    self.pose_last_seen.pop(oid, None)
        except Exception as exc:  # noqa: BLE001
            self._reject("discovery_error", f"{type(exc).__name__}: {exc}")

    def _check_foreign_publishers(self) -> None:
        """Publishers of another type on our input topic never reach us: say so in diagnostics."""
        for topic in self.input_topics[:1] if self.style == "odometry" else []:
            for info in self.get_publishers_info_by_topic(topic):
                if info.topic_type != "nav_msgs/msg/Odometry":
                    # once per publisher endpoint (its node name may read differently while discovery runs)
                    key = f"{topic}:{bytes(info.endpoint_gid).hex()}:{info.topic_type}"
                    if key not in self.foreign_types:
                        self.foreign_types[key] = info.topic_type
                        self._reject("wrong_message_type", f"node {info.node_name!r} publishes {info.topic_type} on "
                                     f"{topic}; expected nav_msgs/msg/Odometry (its messages are ignored)")

    # -- prediction -------------------------------------------------------------------------

    def _process(self, stamp: int) -> None:
        states = self.pending.pop(stamp, {})
        arrived_ns = self.pending_wall.pop(stamp, None)
        self.pending_quiet.pop(stamp, None)
        if self.last_flushed_ms is not None and stamp <= self.last_flushed_ms:
            return
        t0 = time.perf_counter()
        try:
            res = self.predictor.step(stamp, list(states.values()))
            for reason, n in res.rejected.items():
                if reason != "time_jumped_back":
                    self._reject(reason, f"{n} state(s) at stamp {stamp} ms")
            pairs: list[dict[str, Any]] = []
            if res.windows is not None:
                pred = predict_windows(res.windows, self.model)
                # PairPrediction.row(i) of every pair, the columns converted once
                columns = [getattr(pred, name).tolist() for name in _PREDICTION_FIELDS]
                for key, values in zip(res.keys, zip(*columns, strict=True), strict=True):
                    row = dict(zip(_PREDICTION_FIELDS, values, strict=True))
                    row.update(zone_id=key.zone_id, target_id=key.target_id, interacting_id=key.interacting_id,
                               timestamp_ms=stamp, decision="pass" if row["p_pass"] >= 0.5 else "yield")
                    pairs.append(row)
            self._publish(stamp, pairs, states)
            if arrived_ns is not None:
                # from the arrival of the frame's last message to the document's publication
                self.latency_ms.append((time.monotonic_ns() - arrived_ns) / 1e6)
        except Exception as exc:  # noqa: BLE001 - a bug must cost one frame, not the node
            self._reject("internal_error", f"frame {stamp} ms: {type(exc).__name__}: {exc}")
        finally:
            self.expected = set(states)
            stale = stamp - self.config.stale_ms
            for oid in [o for o, t in self.reported_ms.items() if t < stale]:
                del self.reported_ms[oid]
            if len(self.last_stamp_ms) > len(self.reported_ms):
                forget = stamp - RECALL_MS
                for oid in [o for o, t in self.last_stamp_ms.items() if t < forget]:
                    del self.last_stamp_ms[oid]
            self.last_flushed_ms = stamp if self.last_flushed_ms is None else max(self.last_flushed_ms, stamp)
            self.frames += 1
            self.cycle_ms.append((time.perf_counter() - t0) * 1000.0)
            # no message could arrive while this frame was processed: the others' quiet time starts now
            now = time.monotonic_ns()
            for other in self.pending_quiet:
                self.pending_quiet[other] = now

    def _publish(self, stamp: int, pairs: list[dict[str, Any]], states: dict[str, ObjectState]) -> None:
        doc_pairs = [{**p, "target_id": _int_id(p["target_id"]), "interacting_id": _int_id(p["interacting_id"])}
                     for p in pairs]
        text = predictions_document(stamp / 1000.0, doc_pairs, self.frame_id)
        self.pub_predictions.publish(String(data=text))
        self.predictions_published += 1
        self.pairs_last = len(pairs)
        if self.publish_markers and self.pub_markers.get_subscription_count() > 0:
            # building a MarkerArray costs ~0.1 ms per pair: only for a listener (RViz)
            self.pub_markers.publish(self._markers(stamp, pairs, states))

    def _markers(self, stamp: int, pairs: list[dict[str, Any]], states: dict[str, ObjectState]) -> MarkerArray:
        arr = MarkerArray()
        sec, nsec = divmod(stamp, 1000)
        lifetime = Duration(seconds=self.marker_lifetime).to_msg()
        for i, zone in enumerate(self.scene.zones):
            m = Marker(ns="conflict_points", id=i, type=Marker.SPHERE, action=Marker.ADD, lifetime=lifetime)
            m.header.frame_id = self.frame_id
            m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(nsec) * 1_000_000
            m.pose.position = Point(x=float(zone.point[0]), y=float(zone.point[1]), z=0.0)
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = 1.5
            m.color = ColorRGBA(r=1.0, g=0.8, b=0.0, a=0.8)
            m.text = zone.id
            arr.markers.append(m)
        for i, p in enumerate(pairs):
            st = states.get(str(p["target_id"]))
            if st is None:
                continue
            m = Marker(ns="p_pass", id=i, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD, lifetime=lifetime)
            m.header.frame_id = self.frame_id
            m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(nsec) * 1_000_000
            m.pose.position = Point(x=st.x, y=st.y, z=2.0)
            m.pose.orientation.w = 1.0
            m.scale.z = 1.5
            pp = float(p["p_pass"])
            m.color = ColorRGBA(r=1.0 - pp, g=pp, b=0.0, a=1.0)  # green: pass, red: yield
            m.text = f"{p['target_id']} vs {p['interacting_id']}: P(pass)={pp:.2f}"
            arr.markers.append(m)
        return arr

    def _publish_diagnostics(self) -> None:
        try:
            self._check_foreign_publishers()
        except Exception:  # noqa: BLE001, S110 - graph queries are best effort
            pass
        st = DiagnosticStatus(name=f"{NODE_NAME}: predictor", hardware_id=NODE_NAME)
        cyc = np.array(self.cycle_ms) if self.cycle_ms else np.array([0.0])
        lat = np.array(self.latency_ms) if self.latency_ms else np.array([0.0])
        cyc_p50, cyc_p99 = np.percentile(cyc, [50, 99]).tolist()
        lat_p50, lat_p99 = np.percentile(lat, [50, 99]).tolist()
        bad = sum(v for k, v in self.rejected.items() if k != "time_jumped_back")
        st.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        st.message = f"{len(self.predictor.tracks)} objects, {self.pairs_last} active pairs" + (
            f", {bad} inputs rejected" if bad else "")
        values = {
            "tracked_objects": len(self.predictor.tracks),
            "active_pairs": self.pairs_last,
            "frames_processed": self.frames,
            "cycle_time_p50_ms": cyc_p50,
            "cycle_time_p99_ms": cyc_p99,
            "cycle_time_max_ms": float(cyc.max()),
            "latency_p50_ms": lat_p50,
            "latency_p99_ms": lat_p99,
            "latency_max_ms": float(lat.max()),
            "predictions_published": self.predictions_published,
            "predictions_subscribers": self.pub_predictions.get_subscription_count(),
            "pending_frames": len(self.pending),
            "late_samples_added": self.late_added,
            "history_resets": self.predictor.resets,
            "model_file": self.model_path,
            "input_topics": len(self.input_topics),
        }
        values.update({f"rejected.{k}": v for k, v in sorted(self.rejected.items())})
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    # -- model reload ----------------------------------------------------------------------

    def _try_load(self, path: str) -> tuple[bool, str]:
        try:
            model = load_model(resolve_existing(path or str(default_model_path())))
        except Exception as exc:  # noqa: BLE001 - ModelFileError names the problem; anything else must not stop us
            if not isinstance(exc, ModelFileError):
                exc = ModelFileError(f"{path}: {type(exc).__name__}: {exc}")
            self.get_logger().error(f"model not reloaded, keeping {self.model_path}: {exc}")
            self.rejected["bad_model_file"] += 1
            return False, str(exc)
        self.model = model
        self.model_path = path or str(default_model_path())
        self.get_logger().info(f"model reloaded from {self.model_path}")
        return True, f"loaded {self.model_path}"

    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        for prm in params:
            if prm.name == "model_file":
                ok, why = self._try_load(prm.value)
                if not ok:
                    return SetParametersResult(successful=False, reason=why)
            elif prm.name in ("max_target_dist_m", "max_interacting_dist_m"):
                if not (isinstance(prm.value, float) and prm.value > 0):
                    return SetParametersResult(successful=False, reason=f"{prm.name} must be a positive number")
                setattr(self.config, prm.name, float(prm.value))
            elif prm.name == "publish_markers":
                self.publish_markers = bool(prm.value)
            elif prm.name == "marker_lifetime_s":
                self.marker_lifetime = float(prm.value)
        return SetParametersResult(successful=True)

    def _on_reload(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self._try_load(self.model_path)
        return response


def _int_id(oid: str) -> int | str:
    return int(oid) if str(oid).isdigit() else oid


def main(args: list[str] | None = None) -> int:
    """Entry point of ``cpt_predictor_node`` (``ros2 run cpt_predictor cpt_predictor_node``)."""
    rclpy.init(args=args)
    node = None
    try:
        node = CptPredictorNode()
        rclpy.spin(node)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except Exception as exc:  # noqa: BLE001 - start-up errors: one clear line, not a traceback
        # one line (a YAML error's text spans several: its context, a caret, the problem)
        text = " ".join(line.strip() for line in str(exc).splitlines() if line.strip())
        print(f"cpt_predictor_node: error: {text}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
