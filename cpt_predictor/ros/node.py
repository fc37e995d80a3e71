"""``cpt_predictor_node``: the ROS 2 adapter over the predictor core.

Thin by design: a message becomes an :class:`~cpt_predictor.formats.track_messages.ObjectState`
(:mod:`cpt_predictor.ros.node_inputs`, per ``input_style``: ``odometry``, ``pose``, ``autoware``,
``autoware_predicted``), the
:class:`~cpt_predictor.online.frame_assembler.FrameAssembler` turns states into complete frames (every rule
about stamps, frames and time jumps lives there), :class:`~cpt_predictor.online.warm_starts.StreamPredictor`
predicts and :func:`~cpt_predictor.formats.prediction_rows.prediction_rows` makes the rows (the code path
of ``cpt-predictor predict``), and the rows go out as JSON, the typed message, Autoware's
PredictedObjects (every object of the frame, :mod:`cpt_predictor.ros.autoware_output`), RViz markers
(:mod:`cpt_predictor.ros.markers`) and diagnostics.  Topics are private names (``~/input/...``,
``~/output/...``, ``~/debug/...``: :mod:`cpt_predictor.formats.topics`), remapped by the launch files.  This module
declares and applies the parameters (what they mean: :mod:`cpt_predictor.ros.parameters`), creates
the subscriptions, publishers and timers, and times each frame.

Bad input is rejected with a warning (throttled per reason) and counted by reason in ``/diagnostics``
(``rejected.<reason>``); predictions for the other pairs go on.  The frame assembler's time-line
events (a loop, a seek) are logged and counted apart (``events.<name>``).  ``model_file``,
``max_target_dist_m``, ``max_interacting_dist_m``, ``publish_markers`` and ``marker_lifetime_s`` can
be set at run time: the on-set callback only validates (it loads a model file to check it), the
post-set callback applies, so a request that fails changes nothing.
"""

from __future__ import annotations

import copy
import gc
import sys
import time
from collections import Counter
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from cpt_predictor.forecast.driver_model import warm_up as warm_up_modes
from cpt_predictor.formats.prediction_document import predictions_document
from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.model.model_file import ModelFile, ModelFileError, load_model
from cpt_predictor.online.frame_assembler import AssembledFrame, FrameAssembler
from cpt_predictor.online.frame_rows import frame_rows
from cpt_predictor.online.frame_skipping import frames_to_predict
from cpt_predictor.online.scene_predictor import predictor_for_zones
from cpt_predictor.online.warm_starts import StreamPredictor
from cpt_predictor.pair.pair_model import warm_up_prediction
from cpt_predictor.ros.autoware_output import AutowarePredictedObjects, FrameObjects
from cpt_predictor.ros.markers import prediction_markers
from cpt_predictor.ros.node_diagnostics import (
    OFF_MAP_ALONE,
    FrameTimes,
    counted,
    map_frame_warning,
    predictor_status,
)
from cpt_predictor.ros.node_inputs import NodeInputs
from cpt_predictor.ros.parameters import (
    PARAMETERS,
    ParameterSpec,
    choice_problem,
    model_path,
    node_settings,
    resolve_existing,
)
from cpt_predictor.ros.processing_time import ProcessingTime
from cpt_predictor.ros.typed_predictions import TypedPredictions
from cpt_predictor.ros.warning_throttle import WarningThrottle
from cpt_predictor.scene.scene import Scene

NODE_NAME = "cpt_predictor"
#: Seconds between two warnings of the same rejection reason.
WARN_THROTTLE_S = 5.0
#: Period of the timer that processes quiet frames (s).
FLUSH_PERIOD_S = 0.002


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
        settings = node_settings(prm)
        self.frame_id, self.style = prm["frame_id"], settings.input_style
        self.scene = (Scene.from_yaml(settings.paths_file, map_path=settings.map_file or None,
                                      origin=settings.map_origin, projector=settings.map_projector)
                      if settings.paths_file
                      else Scene.from_map(settings.map_file, settings.map_origin, projector=settings.map_projector))
        self.model_path = model_path(prm["model_file"], self.scene.kind)  # the map's kind picks the shipped one
        self.model: ModelFile = load_model(resolve_existing(self.model_path))
        warm_up_prediction(self.model)  # every compiled kernel now, not at the first pair (~0.3 s; s uncached)
        warm_up_modes()  # the mode forecast's kernel too
        self.config = settings.predictor
        #: Input the node itself rejects (undecodable bytes, wrong types, a model file that does not load);
        #: the assembler counts the observations it rejects.
        self.rejected: Counter[str] = Counter()
        self.assembler = FrameAssembler(
            predictor_for_zones(self.scene.zones, self.config),
            settings.assembler_config(self.scene.bounds(settings.off_map_margin_m)),
            report=self._warn_rejected, report_event=self._log_event)
        #: The predictions of the stream's frames and their warm starts (the state ``predict`` keeps too).
        self.stream = StreamPredictor()
        self.ego_id = settings.ego_id
        self.row_options = settings.row_options(self.scene.zones, self.scene.lanelet_map)
        self.marker_lifetime = float(prm["marker_lifetime_s"])
        self.publish_markers = bool(prm["publish_markers"])
        #: Models loaded by the on-set callback, taken by the post-set callback.
        self._checked_models: dict[str, ModelFile] = {}
        self._throttle = WarningThrottle(WARN_THROTTLE_S)
        self._last_tick_ns = time.monotonic_ns()
        self.times = FrameTimes()
        self.frames_processed = 0
        #: Frames not predicted because the node fell behind (the overload rule, online/frame_skipping.py).
        self.frames_skipped = 0
        self.max_frame_lag_ms = int(prm["max_frame_lag_ms"])
        #: Observations taken into frames (on the map); none while many were off it: the map's frame is wrong.
        self.objects_on_map = 0
        self.processing_time = ProcessingTime(float(prm["processing_time_tolerance_ms"]),
                                              float(prm["processing_time_consecutive_excess_tolerance_ms"]))
        self.pairs_last = 0
        self.predictions_published = 0
        self._input_lost_warned = 0

        self.pub_predictions = self.create_publisher(String, "~/output/predictions", 100)
        self.pub_markers = self.create_publisher(MarkerArray, "~/debug/markers", 10)
        self.pub_processing_time = self.create_publisher(Float64, "~/debug/processing_time_ms", 10)
        self.typed = TypedPredictions.create(self) if prm["publish_typed"] else None
        self.predicted_objects = (AutowarePredictedObjects.create(self, "~/output/objects")
                                  if prm["publish_predicted_objects"] or self.style == "autoware_predicted"
                                  else None)
        #: The frames' PredictedObjects (every object; objects in no pair along the map's reference paths).
        self.frame_objects = FrameObjects(self.frame_id, self.ego_id, self.scene.distinct_paths,
                                          self.row_options.mode_output, self.style == "autoware_predicted",
                                          self._republish)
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
        self.inputs = NodeInputs(self, self.assembler, self.qos, self._reject, self._publish_frames)
        if self.predicted_objects is not None:
            self.inputs.keep_frame_input = self.frame_objects.keep
            self.inputs.republish = self._republish
        self.odometry_topic = self.resolve_topic_name("~/input/odometry")
        if self.style == "odometry":
            self.inputs.subscribe(Odometry, self.odometry_topic, None)
        elif self.style == "autoware":
            self.inputs.subscribe_tracked_objects(self.resolve_topic_name("~/input/objects"), prm["autoware_classes"])
        elif self.style == "autoware_predicted":
            self.inputs.subscribe_predicted_objects(self.resolve_topic_name("~/input/predicted_objects"),
                                                    prm["autoware_classes"])
        else:
            pose_topics = self.inputs.discover_pose_topics(
                prm["pose_topic_regex"], release_s=max(self.config.stale_ms / 1000.0, 2.0) * 5)
            self.create_timer(float(prm["topic_discovery_period_s"]), pose_topics.discover, clock=self._steady)
        if self.ego_id:
            ego_qos = copy.copy(self.qos)
            ego_qos.reliability = (ReliabilityPolicy.RELIABLE if prm["ego_reliability"] == "reliable"
                                   else ReliabilityPolicy.BEST_EFFORT)
            self.inputs.subscribe(Odometry, "~/input/ego_odometry", self.ego_id, qos=ego_qos, ego=True)
        # armed only while frames are pending (:meth:`_arm_flush_timer`): idle, a 500 Hz timer would cost
        # the executor a wait-set rebuild per tick
        self._flush_timer = self.create_timer(FLUSH_PERIOD_S, self._flush_quiet_frames, clock=self._steady)
        self._flush_timer.cancel()
        self._flush_armed = False
        self.create_timer(float(prm["diagnostics_period_s"]), self._publish_diagnostics, clock=self._steady)
        # Everything built so far (map, scene, model, compiled kernels) lives as long as the node: out of
        # the collector's sight, a full collection no longer walks it (60-90 ms pauses at 200 objects).
        gc.freeze()
        placed = f" ({self.scene.coordinates.describe()})" if self.scene.coordinates is not None else ""
        self.get_logger().info(
            f"{len(self.scene.zones)} conflict zones from {self.scene.source}{placed}; model {self.model_path} "
            f"({self.model.kind}, alpha={self.model.cpt.alpha:.4g}, gamma={self.model.cpt.gamma:.4g}); "
            f"input {self.style}")

    # -- warnings ---------------------------------------------------------------------------

    def _warn_rejected(self, reason: str, detail: str) -> None:
        """A rejection (the node's or the assembler's): a warning, at most one per reason every WARN_THROTTLE_S."""
        if self._throttle.due(reason):
            n = self.assembler.rejected[reason] + self.rejected[reason]
            self.get_logger().warning(f"rejected input ({reason}): {detail} [{n} so far; this warning is throttled]")

    def _log_event(self, name: str, detail: str) -> None:
        """A move of the assembler's time line (a loop, a seek): every one logged."""
        self.get_logger().warning(detail)

    def _reject(self, reason: str, detail: str) -> None:
        """Count and report input the node itself rejects (undecodable bytes, wrong types)."""
        self.rejected[reason] += 1
        self._warn_rejected(reason, detail)

    # -- timing ---------------------------------------------------------------------------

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

    # -- prediction -------------------------------------------------------------------------

    def _publish_frames(self, frames: list[AssembledFrame], received_ns: list[int | None] | None = None) -> None:
        """Predict and publish the assembled frames, oldest first.

        ``received_ns``: per frame, when (system clock ns) the message that completed it was received; the
        stale frames of a drain are skipped (the overload rule, :mod:`cpt_predictor.online.frame_skipping`).
        """
        ages = None
        if received_ns is not None and len(frames) > 1:
            now = time.time_ns()
            ages = [0.0 if r is None else (now - r) / 1e6 for r in received_ns]
        frames, skipped = frames_to_predict(frames, ages, self.max_frame_lag_ms)
        if skipped:
            self.frames_skipped += len(skipped)
            if self._throttle.due("frames_skipped"):
                self.get_logger().warning(
                    f"falling behind the input: skipped frames {skipped[0].stamp_ms}..{skipped[-1].stamp_ms} ms "
                    f"(received more than max_frame_lag_ms = {self.max_frame_lag_ms} ms before), "
                    f"predicted {frames[-1].stamp_ms} ms [{self.frames_skipped} skipped so far; throttled]")
        for frame in frames:
            t0 = time.perf_counter()
            try:
                self._publish(frame.stamp_ms, frame_rows(self.stream, frame.stamp_ms, frame.result, frame.states,
                                                         self.model, self.row_options), frame.states)
                self.times.latency_ms.append((time.monotonic_ns() - frame.arrived_ns) / 1e6)
            except Exception as exc:  # noqa: BLE001 - a bug must cost one frame, not the node
                self._reject("internal_error", f"frame {frame.stamp_ms} ms: {type(exc).__name__}: {exc}")
            self.frames_processed += 1
            self.objects_on_map += len(frame.states)
            self.times.cycle_ms.append(frame.step_ms + (time.perf_counter() - t0) * 1000.0)
            self.processing_time.add(frame.stamp_ms, self.times.cycle_ms[-1])
            self.pub_processing_time.publish(Float64(data=self.times.cycle_ms[-1]))
        if frames:
            self.assembler.processing_ended()
        if bool(self.assembler.pending) != self._flush_armed:
            self._arm_flush_timer()

    def _publish(self, stamp: int, pairs: list[dict[str, Any]], states: dict[str, ObjectState]) -> None:
        # every output is built for a listener only (a subscriber that is not matched yet would not get it either)
        if self.pub_predictions.get_subscription_count() > 0:
            self.pub_predictions.publish(String(data=predictions_document(stamp / 1000.0, pairs, self.frame_id)))
            self.predictions_published += 1
        if self.typed is not None:
            self.typed.publish(stamp, pairs, self.frame_id)
        if self.predicted_objects is not None:
            upstream = self.frame_objects.take(stamp)
            if self.predicted_objects.wanted():
                self.predicted_objects.publish(self.frame_objects.message(stamp, pairs, states, upstream))
        self.pairs_last = len(pairs)
        if self.publish_markers and self.pub_markers.get_subscription_count() > 0:
            # building a MarkerArray costs ~0.1 ms per pair: only for a listener (RViz)
            self.pub_markers.publish(prediction_markers(stamp, pairs, states, self.scene.zones, self.frame_id,
                                                        self.marker_lifetime))

    def _republish(self, msg: Any) -> None:
        """Companion: an upstream message of no published frame goes out as it came (no object is ever lost)."""
        if self.style == "autoware_predicted" and self.predicted_objects is not None:
            self.predicted_objects.publish(msg)

    def _publish_diagnostics(self) -> None:
        try:
            if self.style == "odometry":
                self.inputs.check_foreign_publishers(self.odometry_topic)
        except Exception:  # noqa: BLE001 - graph queries are best effort
            pass
        a = self.assembler
        lost = self.inputs.lost()
        if lost > self._input_lost_warned and self._throttle.due("input_lost"):
            self._input_lost_warned = lost
            self.get_logger().warning(
                f"{lost} input messages lost in the subscription queue (input_depth {self.qos.depth}) before the "
                "node took them: frames were lost, not skipped by max_frame_lag_ms; raise input_depth to at least "
                "the objects per frame x (max_frame_lag_ms / period + 2) [throttled]")
        off = a.rejected.get("off_map", 0)
        if self.objects_on_map == 0 and off >= OFF_MAP_ALONE and self._throttle.due("no_object_on_map"):
            self.get_logger().warning(map_frame_warning(self.scene, off))
        rejected = a.rejected + self.rejected
        values = {
            "tracked_objects": a.tracked_objects,
            "active_pairs": self.pairs_last,
            "frames_processed": self.frames_processed,
            "frames_skipped": self.frames_skipped,
            "input_lost": lost,
            **self.times.values(),
            "predictions_published": self.predictions_published,
            "predictions_subscribers": self.pub_predictions.get_subscription_count(),
            "pending_frames": len(a.pending),
            "held_observations": a.held_observations(),
            "late_samples_added": a.late_added,
            "history_resets": a.predictor.resets,
            "model_file": self.model_path,
            "input_topics": len(self.inputs.pose_topics.subscriptions) if self.inputs.pose_topics is not None else 1,
            **self.processing_time.values(),
            **counted("rejected", rejected), **counted("events", a.events), **counted("skipped", self.inputs.skipped),
            "typed_output": "on" if self.typed is not None and self.typed.publisher is not None else "off",
        }
        arr = DiagnosticArray(status=[predictor_status(NODE_NAME, values, sum(rejected.values()),
                                                       self.processing_time)])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    # -- parameters and model reload ---------------------------------------------------------

    def _load_checked(self, path: str) -> tuple[ModelFile | None, str]:
        """(the model file at ``path``, "") or (None, why it does not load); counted as ``bad_model_file``."""
        try:
            return load_model(resolve_existing(model_path(path, self.scene.kind))), ""
        except Exception as exc:  # noqa: BLE001 - ModelFileError names the problem; anything else must not stop us
            if not isinstance(exc, ModelFileError):
                exc = ModelFileError(f"{path}: {type(exc).__name__}: {exc}")
            self.get_logger().error(f"model not loaded, keeping {self.model_path}: {exc}")
            self.rejected["bad_model_file"] += 1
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
                self.model_path = model_path(prm.value, self.scene.kind)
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
