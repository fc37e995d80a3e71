"""``cpt_predictor_node``: the ROS 2 adapter over the predictor core.

Thin by design: a message becomes an :class:`~cpt_predictor.formats.track_messages.ObjectState`
(:func:`~cpt_predictor.formats.track_messages.observed_state`), the
:class:`~cpt_predictor.online.frame_assembler.FrameAssembler` turns states into complete frames (every rule
about stamps, frames and time jumps lives there), :func:`~cpt_predictor.pair.pair_model.predict_windows`
predicts (the code path of ``cpt-predictor predict``), and the result goes out as JSON, RViz markers
and diagnostics.  This module holds subscriptions, timers, publishers and parameters
(:mod:`cpt_predictor.ros.parameters`).

Inputs (parameter ``input_style``):

* ``odometry``: one ``nav_msgs/Odometry`` topic (``odometry_topic``); ``child_frame_id`` is the
  object's id;
* ``pose``: one topic per object matching ``pose_topic_regex`` (``PoseStamped`` or ``Odometry``,
  discovered at run time, released when the object goes stale).

Bad input is rejected with a throttled warning and counted by reason in ``/diagnostics``
(``rejected.<reason>``); predictions for the other pairs go on.  ``model_file``,
``max_target_dist_m``, ``max_interacting_dist_m``, ``publish_markers`` and ``marker_lifetime_s`` can
be set at run time: the on-set callback only validates (it loads a model file to check it), the
post-set callback applies, so a request that fails changes nothing.
"""

from __future__ import annotations

import copy
import gc
import math
import re
import sys
import time
from collections import Counter, deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import ColorRGBA, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from cpt_predictor.formats.autoware import LABEL_NAMES, TRACKED_OBJECTS_TYPE, tracked_object_states
from cpt_predictor.formats.prediction_document import NO_DECISION, prediction_rows, predictions_document
from cpt_predictor.formats.track_messages import (
    STAMP_EPOCH_NS,
    InputError,
    ObjectState,
    observed_state,
    odometry_fields_of,
    pose_fields_of,
)
from cpt_predictor.model.model_file import ModelFile, ModelFileError, default_model_path, load_model
from cpt_predictor.online.frame_assembler import AssembledFrame, AssemblerConfig, FrameAssembler
from cpt_predictor.online.modes import frame_modes
from cpt_predictor.online.predictor import PredictorConfig
from cpt_predictor.online.scene_predictor import predictor_for_zones
from cpt_predictor.pair.pair_model import predict_windows, warm_up_prediction
from cpt_predictor.ros import custom_types
from cpt_predictor.ros.autoware_output import AutowarePredictedObjects
from cpt_predictor.ros.cdr_fast import odometry_fields, pose_stamped_fields, tracked_objects_fields
from cpt_predictor.ros.parameters import PARAMETERS, ParameterSpec, choice_problem
from cpt_predictor.ros.typed_predictions import TypedPredictions
from cpt_predictor.scene.scene import Scene

NODE_NAME = "cpt_predictor"
#: Seconds between two warnings of the same kind.
WARN_THROTTLE_S = 5.0
#: Period of the timer that processes quiet frames (s).
FLUSH_PERIOD_S = 0.002
#: At most this many queued messages are taken in one subscription callback.
DRAIN_MAX = 5000
#: Reasons that are events, not rejected input (diagnostics do not count them as bad input).
_EVENTS = ("time_jumped_back", "time_jumped_forward")


def resolve_existing(path: str) -> str:
    """``path`` as given if it exists, else relative to the package's source tree (for config files)."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return str(p)
    here = Path(__file__).resolve().parents[2] / p
    return str(here) if here.exists() else str(p)


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The rclpy descriptor of a parameter of the table (its range enforced by rclpy)."""
    d = ParameterDescriptor(description=spec.description, read_only=not spec.dynamic)
    if spec.choices:
        d.additional_constraints = f"one of: {', '.join(spec.choices)}"
    if spec.range is not None:
        low, high = spec.range
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    return d


class CptPredictorNode(Node):
    """Subscribes to tracked objects, publishes pass/yield predictions for every active pair."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters, load map and model (errors are fatal at start), create the I/O."""
        super().__init__(NODE_NAME, **kwargs)
        for spec in PARAMETERS:
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            self.declare_parameter(spec.name, default, descriptor(spec))
        prm = {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}
        for name in ("input_style", "input_reliability", "ego_reliability", "autoware_classes"):
            problem = choice_problem(name, prm[name])
            if problem:
                raise ValueError(problem)
        self.frame_id = prm["frame_id"]
        map_file, paths_file = resolve_existing(prm["map_file"]), prm["paths_file"]
        if not map_file and not paths_file:
            raise ValueError("parameter map_file is empty: give the Lanelet2 map (--ros-args -p map_file:=MAP.osm)")
        self.scene = (Scene.from_yaml(resolve_existing(paths_file), map_path=map_file or None) if paths_file
                      else Scene.from_map(map_file))
        self.model_path = prm["model_file"] or str(default_model_path())
        self.model: ModelFile = load_model(resolve_existing(self.model_path))
        warm_up_prediction(self.model)  # every compiled kernel now, not at the first pair (~0.3 s; s uncached)
        self.config = PredictorConfig(
            window=int(round(prm["history_s"] / prm["dt_s"])),
            dt_ms=int(round(prm["dt_s"] * 1000)),
            max_target_dist_m=prm["max_target_dist_m"],
            max_interacting_dist_m=prm["max_interacting_dist_m"],
            stale_ms=int(prm["stale_timeout_s"] * 1000),
        )
        self.style = prm["input_style"]
        self.assembler = FrameAssembler(
            predictor_for_zones(self.scene.zones, self.config),
            AssemblerConfig(frame_id=self.frame_id, map_box=self.scene.bounds(float(prm["off_map_margin_m"])),
                            single_stream=self.style != "pose", frame_quiet_ms=int(prm["frame_quiet_ms"]),
                            ego_id=prm["ego_id"] if prm["ego_odometry_topic"] else "",
                            time_jump_ms=int(prm["time_jump_ms"]), jump_confirm_ms=int(prm["jump_confirm_ms"]),
                            max_stamp_ahead_ms=int(prm["max_stamp_ahead_ms"])),
            report=self._warn)
        self.ego_id = prm["ego_id"] if prm["ego_odometry_topic"] else ""
        self.predict_ego_decision = bool(prm["predict_ego_decision"])
        self.marker_lifetime = float(prm["marker_lifetime_s"])
        self.publish_modes = bool(prm["publish_modes"])
        #: Per zone: the merging path, on which a target's modes lie.
        self._merging_paths = {z.id: z.path("merging") for z in self.scene.zones}
        self.publish_markers = bool(prm["publish_markers"])
        #: Models loaded by the on-set callback, taken by the post-set callback.
        self._checked_models: dict[str, ModelFile] = {}
        #: Objects left out on purpose, not bad input (style autoware: a pedestrian is ``not_a_vehicle``).
        self.skipped: Counter[str] = Counter()
        self._warned: dict[str, float] = {}
        self._last_tick_ns = time.monotonic_ns()
        self.cycle_ms: deque[float] = deque(maxlen=1000)
        self.latency_ms: deque[float] = deque(maxlen=1000)
        self.frames = 0
        self.pairs_last = 0
        self.predictions_published = 0

        self.pub_predictions = self.create_publisher(String, "~/predictions", 100)
        self.pub_markers = self.create_publisher(MarkerArray, "~/markers", 10)
        self.typed = TypedPredictions.create(self) if prm["publish_typed"] else None
        self.predicted_objects = (AutowarePredictedObjects.create(self, prm["predicted_objects_topic"])
                                  if prm["predicted_objects_topic"] else None)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reload_model", self._on_reload)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        #: The timers run on wall time (steady): with ``use_sim_time`` the quiet rule and the diagnostics
        #: must not wait for /clock.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.qos = copy.copy(qos_profile_sensor_data)  # a shallow copy: its durations are not deep-copyable
        self.qos.depth = int(prm["input_depth"])
        if prm["input_reliability"] == "reliable":
            self.qos.reliability = ReliabilityPolicy.RELIABLE
        self._deserialize = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr
        self.pose_subs: dict[str, Any] = {}
        self.pose_last_seen: dict[str, float] = {}
        self.foreign_types: dict[str, str] = {}
        if self.style == "odometry":
            self.input_topics = [prm["odometry_topic"]]
            self._subscribe(Odometry, self.input_topics[0], None)
        elif self.style == "autoware":
            self.input_topics = [prm["tracked_objects_topic"]]
            self._subscribe_tracked_objects(self.input_topics[0], prm["autoware_classes"])
        else:
            self.pose_regex = re.compile(prm["pose_topic_regex"])
            if self.pose_regex.groups < 1:
                raise ValueError("pose_topic_regex needs a group for the object id")
            self.input_topics = []
            self.create_timer(float(prm["topic_discovery_period_s"]), self._discover_topics, clock=self._steady)
        if self.ego_id:
            ego_qos = copy.copy(self.qos)
            ego_qos.reliability = (ReliabilityPolicy.RELIABLE if prm["ego_reliability"] == "reliable"
                                   else ReliabilityPolicy.BEST_EFFORT)
            self._subscribe(Odometry, prm["ego_odometry_topic"], self.ego_id, qos=ego_qos, ego=True)
        # armed only while frames are pending (:meth:`_arm_flush_timer`): idle, a 500 Hz timer would cost
        # the executor a wait-set rebuild per tick
        self._flush_timer = self.create_timer(FLUSH_PERIOD_S, self._flush_quiet_frames, clock=self._steady)
        self._flush_timer.cancel()
        self._flush_armed = False
        self.create_timer(float(prm["diagnostics_period_s"]), self._publish_diagnostics, clock=self._steady)
        # Everything built so far (map, scene, model, compiled kernels) lives as long as the node: out of
        # the collector's sight, a full collection no longer walks it (60-90 ms pauses at 200 objects).
        gc.freeze()
        self.get_logger().info(
            f"{len(self.scene.zones)} conflict zones from {self.scene.source}; model {self.model_path} "
            f"({self.model.kind}, alpha={self.model.cpt.alpha:.4g}, gamma={self.model.cpt.gamma:.4g}); "
            f"input {self.style}")

    # -- warnings ---------------------------------------------------------------------------

    def _warn(self, reason: str, detail: str) -> None:
        """The assembler's report: every event logged, rejections throttled per reason."""
        if reason in _EVENTS:
            self.get_logger().warning(detail)
            return
        now = time.monotonic()
        if now - self._warned.get(reason, -math.inf) >= WARN_THROTTLE_S:
            self._warned[reason] = now
            n = self.assembler.rejected[reason]
            self.get_logger().warning(f"rejected input ({reason}): {detail} [{n} so far; this warning is throttled]")

    def _reject(self, reason: str, detail: str) -> None:
        """Count and report input the node itself rejects (undecodable bytes, wrong types)."""
        self.assembler.rejected[reason] += 1
        self._warn(reason, detail)

    # -- input ------------------------------------------------------------------------------

    def _draining_subscription(self, cls: type, topic: str, qos: Any,
                               on_raw: Callable[[bytes, int | None], list[AssembledFrame]]) -> Any:
        """A raw subscription whose one callback takes every message already queued, in order.

        Per message, rclpy's executor costs a wait-set rebuild and its deserializer ~70 us; a burst
        of N objects per frame then costs N of each.  Here one callback drains the queue through
        ``on_raw(bytes, clock_ms) -> completed frames``, then publishes the frames.
        """
        sub = self.create_subscription(cls, topic, lambda raw: None, qos, raw=True)

        def callback(raw: bytes) -> None:
            clock_ms = self._clock_ms()
            frames: list[AssembledFrame] = []
            try:
                frames += on_raw(raw, clock_ms)
                with sub.handle:
                    for _ in range(DRAIN_MAX):
                        taken = sub.handle.take_message(sub.msg_type, True)
                        if taken is None:
                            break
                        frames += on_raw(taken[0], clock_ms)
            except Exception as exc:  # noqa: BLE001 - e.g. the subscription was destroyed meanwhile
                self._reject("internal_error", f"{topic}: {type(exc).__name__}: {exc}")
            self._publish_frames(frames)

        sub.callback = callback
        return sub

    def _subscribe(self, cls: type, topic: str, object_id: str | None, qos: Any = None, ego: bool = False) -> Any:
        """An Odometry or PoseStamped input: each message one observation.

        :mod:`cpt_predictor.ros.cdr_fast` reads the fields of a usual message in ~1.5 us, anything
        else goes through rosbags' deserializer (~13 us).  ``object_id`` None: the id is the
        odometry's ``child_frame_id`` (one topic for all objects).  ``ego``: the ego vehicle's
        odometry (its ``child_frame_id`` is its body frame, not an id).
        """
        odometry = cls is Odometry
        typename = "nav_msgs/msg/Odometry" if odometry else "geometry_msgs/msg/PoseStamped"
        fast, of_msg = (odometry_fields, odometry_fields_of) if odometry else (pose_stamped_fields, pose_fields_of)
        prefix = "ego_" if ego else ""

        def on_raw(raw: bytes, clock_ms: int | None) -> list[AssembledFrame]:
            fields = fast(raw)
            if fields is None:
                try:
                    fields = of_msg(self._deserialize(raw, typename))
                except Exception as exc:  # noqa: BLE001 - bad bytes must never stop the node
                    self._reject(prefix + "malformed_message", f"{topic}: {type(exc).__name__}: {exc}")
                    return []
            oid = fields.child_frame_id if object_id is None else object_id
            if object_id is not None and not ego:
                self.pose_last_seen[object_id] = time.monotonic()
            try:
                state = observed_state(fields, oid)
            except InputError as exc:
                self._reject(prefix + exc.reason, str(exc))
                return []
            if ego:
                return self.assembler.add_ego(state, clock_ms=clock_ms)
            return self.assembler.add(state, clock_ms=clock_ms)

        return self._draining_subscription(cls, topic, qos or self.qos, on_raw)

    def _subscribe_tracked_objects(self, topic: str, class_names: list[str]) -> Any:
        """Style ``autoware``: one ``TrackedObjects`` message is a whole frame (decoded by :mod:`~.autoware`)."""
        from autoware_perception_msgs.msg import TrackedObjects  # style autoware only: the vendored package

        classes = {label for label, name in LABEL_NAMES.items() if name in class_names}
        deserialize = custom_types.typestore().deserialize_cdr

        def on_raw(raw: bytes, clock_ms: int | None) -> list[AssembledFrame]:
            try:
                fields = tracked_objects_fields(raw)  # the fast path; None: anything unusual, for rosbags to judge
                res = tracked_object_states(deserialize(raw, TRACKED_OBJECTS_TYPE) if fields is None else fields,
                                            classes)
            except Exception as exc:  # noqa: BLE001 - bad bytes must never stop the node
                self._reject("malformed_message", f"{topic}: {type(exc).__name__}: {exc}")
                return []
            self.skipped.update(res.skipped)
            for err in res.errors:
                self._reject(err.reason, str(err))
            frames: list[AssembledFrame] = []
            for state in res.states:
                frames += self.assembler.add(state, clock_ms=clock_ms)
            if res.states:
                frames += self.assembler.complete_through(max(st.t_ms for st in res.states))
            return frames

        return self._draining_subscription(TrackedObjects, topic, self.qos, on_raw)

    def _clock_ms(self) -> int | None:
        """The node's clock (sim time once /clock came, else wall) on the stamps' time base; None if unset."""
        ns = self.get_clock().now().nanoseconds
        return (ns - STAMP_EPOCH_NS) // 1_000_000 if ns > 0 else None

    def _arm_flush_timer(self) -> None:
        """Run the quiet-frame timer while frames are pending, cancel it when none are."""
        if self.assembler.pending:
            if not self._flush_armed:
                self._last_tick_ns = time.monotonic_ns()  # its first tick is on time, not late
                self._flush_timer.reset()
                self._flush_armed = True
        elif self._flush_armed:
            self._flush_timer.cancel()
            self._flush_armed = False

    def _flush_quiet_frames(self) -> None:
        """Process the frames that got no message for ``frame_quiet_ms``."""
        now = time.monotonic_ns()
        gap, self._last_tick_ns = now - self._last_tick_ns, now
        if gap > 5 * FLUSH_PERIOD_S * 1e9:
            # The timer is late: the process did not run for a while (a busy machine), so messages
            # may be waiting in the queue; let them in before calling any frame quiet.
            self._arm_flush_timer()
            return
        self._publish_frames(self.assembler.quiet_frames(now))

    def _discover_topics(self) -> None:
        try:
            now = time.monotonic()
            for name, types in self.get_topic_names_and_types():
                m = self.pose_regex.match(name)
                if not m or name in self.pose_subs:
                    continue
                if "geometry_msgs/msg/PoseStamped" in types:
                    cls = PoseStamped
                elif "nav_msgs/msg/Odometry" in types:
                    cls = Odometry
                else:
                    if self.foreign_types.get(name) != ",".join(types):
                        self.foreign_types[name] = ",".join(types)
                        self._reject("wrong_message_type", f"{name} carries {types}, expected PoseStamped or Odometry")
                    continue
                self.pose_subs[name] = self._subscribe(cls, name, m.group(1))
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

    def _publish_frames(self, frames: list[AssembledFrame]) -> None:
        """Predict and publish the assembled frames, oldest first."""
        for frame in frames:
            t0 = time.perf_counter()
            try:
                self._publish(frame.stamp_ms, self._rows(frame), frame.states)
                # from the arrival of the frame's last message to the document's publication
                self.latency_ms.append((time.monotonic_ns() - frame.arrived_ns) / 1e6)
            except Exception as exc:  # noqa: BLE001 - a bug must cost one frame, not the node
                self._reject("internal_error", f"frame {frame.stamp_ms} ms: {type(exc).__name__}: {exc}")
            self.frames += 1
            self.cycle_ms.append(frame.step_ms + (time.perf_counter() - t0) * 1000.0)
        if frames:
            self.assembler.processing_ended()
        if bool(self.assembler.pending) != self._flush_armed:
            self._arm_flush_timer()

    def _rows(self, frame: AssembledFrame) -> list[dict[str, Any]]:
        """The prediction rows of a frame's pairs (:func:`~.prediction_document.prediction_rows`)."""
        res = frame.result
        if res is None or res.windows is None:
            return []
        pred = predict_windows(res.windows, self.model)
        rows = prediction_rows(res.keys, pred, self.ego_id)
        if self.publish_modes and rows:  # frame_modes gives none for modes of no steps (shape (P, 0))
            modes = frame_modes(self._merging_paths, [r["zone_id"] for r in rows], pred.s_pass, pred.s_yield,
                                pred.p_pass, pred.p_yield, float(self.model.utility.dt))
            for row, m in zip(rows, modes, strict=True):
                if m:
                    row["modes"] = m
        return [self._ego_view(row) for row in rows] if self.ego_id else rows

    def _ego_view(self, row: dict[str, Any]) -> dict[str, Any]:
        """The ego as the target: its own decision only with ``predict_ego_decision`` (p_Iy and TTCs stay)."""
        if row["target_id"] == self.ego_id and not self.predict_ego_decision:
            row.update(p_pass=math.nan, p_yield=math.nan, v_pass=math.nan, v_yield=math.nan, decision=NO_DECISION)
            row.pop("modes", None)
        return row

    def _publish(self, stamp: int, pairs: list[dict[str, Any]], states: dict[str, ObjectState]) -> None:
        text = predictions_document(stamp / 1000.0, pairs, self.frame_id)
        self.pub_predictions.publish(String(data=text))
        if self.typed is not None:
            self.typed.publish(stamp, pairs, self.frame_id)
        if self.predicted_objects is not None:
            self.predicted_objects.publish(stamp, pairs, states, self.frame_id)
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
            m.color = ColorRGBA(r=1.0 - pp, g=pp, b=0.0, a=1.0) if math.isfinite(pp) else ColorRGBA(
                r=0.5, g=0.5, b=0.5, a=1.0)  # green: pass, red: yield, grey: the ego's own (not predicted)
            m.text = f"{p['target_id']} vs {p['interacting_id']}: P(pass)={pp:.2f}"
            if "p_pass_if_ego_yields" in p:  # what the planner asks: P(pass) if the ego yields / continues
                m.text += (f" (ego yields: {p['p_pass_if_ego_yields']:.2f}, continues: "
                           f"{p['p_pass_if_ego_continues']:.2f})")
            arr.markers.append(m)
            for j, mode in enumerate(p.get("modes", [])):
                line = Marker(ns="modes", id=2 * i + j, type=Marker.LINE_STRIP, action=Marker.ADD, lifetime=lifetime)
                line.header = m.header
                line.pose.orientation.w = 1.0
                line.scale.x = 0.3
                green = mode.decision == "pass"  # green: the passing trajectory, red: the yielding one
                line.color = ColorRGBA(r=0.0 if green else 1.0, g=1.0 if green else 0.0, b=0.0,
                                       a=float(max(0.1, mode.probability)))
                line.points = [Point(x=x, y=y, z=0.5) for x, y in zip(mode.x, mode.y, strict=True)]
                arr.markers.append(line)
        return arr

    def _publish_diagnostics(self) -> None:
        try:
            self._check_foreign_publishers()
        except Exception:  # noqa: BLE001 - graph queries are best effort
            pass
        a = self.assembler
        st = DiagnosticStatus(name=f"{NODE_NAME}: predictor", hardware_id=NODE_NAME)
        cyc = np.array(self.cycle_ms) if self.cycle_ms else np.array([0.0])
        lat = np.array(self.latency_ms) if self.latency_ms else np.array([0.0])
        cyc_p50, cyc_p99 = np.percentile(cyc, [50, 99]).tolist()
        lat_p50, lat_p99 = np.percentile(lat, [50, 99]).tolist()
        bad = sum(v for k, v in a.rejected.items() if k not in _EVENTS)
        st.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        st.message = f"{a.tracked_objects} objects, {self.pairs_last} active pairs" + (
            f", {bad} inputs rejected" if bad else "")
        values = {
            "tracked_objects": a.tracked_objects,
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
            "pending_frames": len(a.pending),
            "held_observations": a.held_observations(),
            "late_samples_added": a.late_added,
            "history_resets": a.predictor.resets,
            "model_file": self.model_path,
            "input_topics": len(self.input_topics),
        }
        values.update({f"rejected.{k}": v for k, v in sorted(a.rejected.items())})
        values.update({f"skipped.{k}": v for k, v in sorted(self.skipped.items())})
        values["typed_output"] = "on" if self.typed is not None and self.typed.publisher is not None else "off"
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    # -- parameters and model reload ---------------------------------------------------------

    def _load_checked(self, path: str) -> tuple[ModelFile | None, str]:
        """(the model file at ``path``, "") or (None, why it does not load); counted as ``bad_model_file``."""
        try:
            return load_model(resolve_existing(path or str(default_model_path()))), ""
        except Exception as exc:  # noqa: BLE001 - ModelFileError names the problem; anything else must not stop us
            if not isinstance(exc, ModelFileError):
                exc = ModelFileError(f"{path}: {type(exc).__name__}: {exc}")
            self.get_logger().error(f"model not loaded, keeping {self.model_path}: {exc}")
            self.assembler.rejected["bad_model_file"] += 1
            return None, str(exc)

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """On-set: validate only (rclpy has checked types and ranges); a model file is loaded to check it."""
        self._checked_models.clear()
        for prm in params:
            problem = choice_problem(prm.name, prm.value)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
            if prm.name == "model_file":
                model, why = self._load_checked(prm.value)
                if model is None:
                    return SetParametersResult(successful=False, reason=why)
                warm_up_prediction(model)  # its kernels before it serves a frame
                self._checked_models[prm.value] = model
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Post-set: every parameter of the request was accepted; apply them."""
        for prm in params:
            if prm.name == "model_file":
                self.model = self._checked_models.pop(prm.value)
                self.model_path = prm.value or str(default_model_path())
                self.get_logger().info(f"model loaded from {self.model_path}")
            elif prm.name in ("max_target_dist_m", "max_interacting_dist_m"):
                setattr(self.config, prm.name, float(prm.value))
            elif prm.name == "publish_markers":
                self.publish_markers = bool(prm.value)
            elif prm.name == "marker_lifetime_s":
                self.marker_lifetime = float(prm.value)

    def _on_reload(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        model, why = self._load_checked(self.model_path)
        if model is not None:
            self.model = model
            self.get_logger().info(f"model reloaded from {self.model_path}")
        response.success, response.message = model is not None, why or f"loaded {self.model_path}"
        return response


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
