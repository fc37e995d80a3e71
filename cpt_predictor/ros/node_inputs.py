"""The node's inputs: one draining raw subscription per topic, each message decoded into observations.

Per input style (parameter ``input_style``):

* ``odometry``: one ``nav_msgs/Odometry`` topic; ``child_frame_id`` is the object's id;
* ``pose``: one topic per object (``PoseStamped`` or ``Odometry``), found at run time
  (:mod:`cpt_predictor.ros.pose_topics`);
* ``autoware``: ``autoware_perception_msgs/TrackedObjects``, one message a whole frame
  (:mod:`cpt_predictor.formats.autoware`);
* ``autoware_predicted`` (companion): an upstream predictor's ``PredictedObjects``, one message a
  whole frame, its vehicles the observations (:mod:`cpt_predictor.formats.predicted_objects_cdr`);

plus the ego vehicle's own odometry.  A message becomes an
:class:`~cpt_predictor.formats.track_messages.ObjectState`
(:func:`~cpt_predictor.formats.track_messages.observed_state`) for the
:class:`~cpt_predictor.online.frame_assembler.FrameAssembler`; what cannot be decoded is rejected by
reason (the node counts and warns), and the frames a callback completes go to the node to publish.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from typing import Any, NamedTuple

from nav_msgs.msg import Odometry
from rosbags.typesys import Stores, get_typestore

from cpt_predictor.formats.autoware import (
    LABEL_NAMES,
    SKIP_NOT_A_VEHICLE,
    TRACKED_OBJECTS_TYPE,
    highest_probability_label,
    tracked_object_states,
)
from cpt_predictor.formats.predicted_objects_cdr import decode as decode_predicted_objects
from cpt_predictor.formats.track_messages import (
    STAMP_EPOCH_NS,
    InputError,
    OdometryFields,
    observed_state,
    odometry_fields_of,
    pose_fields_of,
    stamp_ms,
)
from cpt_predictor.online.frame_assembler import AssembledFrame, FrameAssembler
from cpt_predictor.ros import custom_types
from cpt_predictor.ros.cdr_fast import (
    odometry_fields,
    pose_stamped_fields,
    tracked_objects_fields,
    tracked_objects_records,
)
from cpt_predictor.ros.input_losses import SequenceGaps
from cpt_predictor.ros.pose_topics import PoseTopics
from cpt_predictor.ros.received_clock import ReceivedClock

#: At most this many queued messages are taken in one subscription callback.
DRAIN_MAX = 5000


class _Classification(NamedTuple):
    """An ObjectClassification's two fields (for :func:`~cpt_predictor.formats.autoware.highest_probability_label`)."""

    label: int
    probability: float


class NodeInputs:
    """The input subscriptions of one node, feeding its frame assembler."""

    def __init__(self, node: Any, assembler: FrameAssembler, qos: Any, reject: Callable[[str, str], None],
                 publish_frames: Callable[[list[AssembledFrame], list[int | None]], None]) -> None:
        """``reject(reason, detail)`` counts and reports; ``publish_frames(frames, received_ns)`` gets the frames
        each callback completed and when the message that completed each was received."""
        self._node, self.assembler, self.qos = node, assembler, qos
        self._reject, self._publish_frames = reject, publish_frames
        self._deserialize = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr
        self._clock = ReceivedClock(node)
        #: Objects left out on purpose, not bad input (style autoware: a pedestrian is ``not_a_vehicle``).
        self.skipped: Counter[str] = Counter()
        #: Style ``pose``: the per-object topics (:meth:`discover_pose_topics`).
        self.pose_topics: PoseTopics | None = None
        self._foreign_publishers: set[str] = set()
        #: ``keep_frame_input(stamp_ms, message)``: styles autoware / autoware_predicted keep each message for
        #: its frame's PredictedObjects (None: not kept); ``republish(message)``: the companion's message of
        #: no frame (no vehicle in it) goes out as it came.
        self.keep_frame_input: Callable[[int, Any], None] | None = None
        self.republish: Callable[[Any], None] | None = None
        #: Per input topic: the messages lost in its queue before they were taken (:mod:`~.input_losses`).
        self.losses: dict[str, SequenceGaps] = {}

    def lost(self) -> int:
        """Input messages lost in the subscriptions' queues (their QoS depth overflowed) so far."""
        return sum(g.lost for g in self.losses.values())

    def _clock_ms(self) -> int | None:
        """The node's clock (sim time once /clock came, else wall) on the stamps' time base; None if unset.

        Read at every message of a drain, with sim time the newest /clock received
        (:class:`~cpt_predictor.ros.received_clock.ReceivedClock`): a drain of a backlog runs while the
        time source's callback waits, and a clock read once before it lagged the queued stamps.
        """
        ns = self._clock.now_ns()
        return (ns - STAMP_EPOCH_NS) // 1_000_000 if ns > 0 else None

    def _draining_subscription(self, cls: type, topic: str, qos: Any,
                               on_raw: Callable[[bytes, int | None], list[AssembledFrame]]) -> Any:
        """A raw subscription whose one callback takes every message already queued, in order.

        Per message, rclpy's executor costs a wait-set rebuild and its deserializer ~70 us; a burst
        of N objects per frame then costs N of each.  Here one callback drains the queue through
        ``on_raw(bytes, clock_ms) -> completed frames``, then publishes the frames, with the reception time
        (the middleware's, system clock ns; None where unknown) of the message that completed each (the
        node's overload rule, :mod:`cpt_predictor.online.frame_skipping`).
        """
        sub = self._node.create_subscription(cls, topic, lambda raw: None, qos, raw=True)
        gaps = self.losses.setdefault(sub.topic_name, SequenceGaps())

        def callback(raw: bytes) -> None:
            started_ns = time.monotonic_ns()
            frames: list[AssembledFrame] = []
            received: list[int | None] = []  # per frame: when the message that completed it was received
            try:
                # the publishers' sequence numbers say how many messages the queue lost: with one publisher only
                numbered = self._node.count_publishers(sub.topic_name) == 1
                if not numbered:
                    gaps.forget()
                gaps.received(None)
                frames += on_raw(raw, self._clock_ms())
                received += [None] * len(frames)  # the executor's message: its time is not given
                first_taken: int | None = None
                with sub.handle:
                    for _ in range(DRAIN_MAX):
                        taken = sub.handle.take_message(sub.msg_type, True)
                        if taken is None:
                            break
                        info = taken[1] if isinstance(taken[1], dict) else {}
                        at = info.get("received_timestamp")
                        gaps.received(info.get("publication_sequence_number") if numbered else None)
                        first_taken = at if first_taken is None else first_taken
                        done = on_raw(taken[0], self._clock_ms())  # the clock now, not the drain's start
                        frames += done
                        received += [at] * len(done)
                # the executor's message came before the drain's first: at least as old
                received = [first_taken if r is None else r for r in received]
            except Exception as exc:  # noqa: BLE001 - e.g. the subscription was destroyed meanwhile
                self._reject("internal_error", f"{topic}: {type(exc).__name__}: {exc}")
                received = [None] * len(frames)
            self._publish_frames(frames, received)
            # the other inputs' messages waited in their queues meanwhile: not quiet time for the frames
            self.assembler.busy_ended(started_ns)

        sub.callback = callback
        return sub

    def subscribe(self, cls: type, topic: str, object_id: str | None, qos: Any = None, ego: bool = False) -> Any:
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
            if self.pose_topics is not None and not ego:
                self.pose_topics.heard(oid)
            try:
                state = observed_state(fields, oid)
            except InputError as exc:
                self._reject(prefix + exc.reason, str(exc))
                return []
            if ego:
                return self.assembler.add_ego(state, clock_ms=clock_ms)
            return self.assembler.add(state, clock_ms=clock_ms)

        return self._draining_subscription(cls, topic, qos or self.qos, on_raw)

    def subscribe_tracked_objects(self, topic: str, class_names: list[str]) -> Any:
        """Style ``autoware``: one ``TrackedObjects`` message is a whole frame (decoded by :mod:`~.autoware`)."""
        from autoware_perception_msgs.msg import TrackedObjects  # style autoware only: the vendored package

        classes = {label for label, name in LABEL_NAMES.items() if name in class_names}
        deserialize = custom_types.typestore().deserialize_cdr

        def on_raw(raw: bytes, clock_ms: int | None) -> list[AssembledFrame]:
            try:
                # the fast path (ros.cdr_fast), with every object as it came where the frame's PredictedObjects
                # needs it; None: anything unusual, for rosbags' deserializer to read or reject
                keep = self.keep_frame_input is not None
                fast = tracked_objects_records(raw) if keep else tracked_objects_fields(raw)
                if fast is None:
                    msg = kept = deserialize(raw, TRACKED_OBJECTS_TYPE)
                    sec, nanosec = int(msg.header.stamp.sec), int(msg.header.stamp.nanosec)
                else:
                    msg, kept = fast if keep else (fast, None)
                    sec, nanosec = msg.sec, msg.nanosec
                res = tracked_object_states(msg, classes)
            except Exception as exc:  # noqa: BLE001 - bad bytes must never stop the node
                self._reject("malformed_message", f"{topic}: {type(exc).__name__}: {exc}")
                return []
            self.skipped.update(res.skipped)
            for err in res.errors:
                self._reject(err.reason, str(err))
            if keep and kept.objects:
                self.keep_frame_input(stamp_ms(sec, nanosec), kept)
            frames: list[AssembledFrame] = []
            for state in res.states:
                frames += self.assembler.add(state, clock_ms=clock_ms)
            if res.states:
                frames += self.assembler.complete_through(max(st.t_ms for st in res.states))
            return frames

        return self._draining_subscription(TrackedObjects, topic, self.qos, on_raw)

    def subscribe_predicted_objects(self, topic: str, class_names: list[str]) -> Any:
        """Style ``autoware_predicted`` (companion): an upstream predictor's PredictedObjects, one frame each.

        Its vehicles (``autoware_classes``) are observations like a TrackedObjects' (pose, body-frame
        twist, UUID); the message is kept for its frame (:attr:`keep_frame_input`), and one that holds no
        vehicle (no frame comes of it) is republished as it came at once (:attr:`republish`).
        """
        from autoware_perception_msgs.msg import PredictedObjects  # the vendored package

        classes = {label for label, name in LABEL_NAMES.items() if name in class_names}

        def on_raw(raw: bytes, clock_ms: int | None) -> list[AssembledFrame]:
            try:
                msg = decode_predicted_objects(raw)
            except Exception as exc:  # noqa: BLE001 - bad bytes must never stop the node
                self._reject("malformed_message", f"{topic}: {type(exc).__name__}: {exc}")
                return []
            states = []
            for rec in msg.objects:
                if highest_probability_label(_Classification(lb, p) for lb, p in rec.classification) not in classes:
                    self.skipped[SKIP_NOT_A_VEHICLE] += 1
                    continue
                x, y, _, qx, qy, qz, qw = (float(v) for v in rec.pose)
                fields = OdometryFields(msg.sec, msg.nanosec, msg.frame_id, rec.uuid.hex(), x, y, qx, qy, qz, qw,
                                        float(rec.twist[0]), float(rec.twist[1]))
                try:
                    states.append(observed_state(fields, rec.uuid.hex()))
                except InputError as exc:
                    self._reject(exc.reason, str(exc))
            if not states:
                if self.republish is not None:
                    self.republish(msg)
                return []
            if self.keep_frame_input is not None:
                self.keep_frame_input(stamp_ms(msg.sec, msg.nanosec), msg)
            frames: list[AssembledFrame] = []
            for state in states:
                frames += self.assembler.add(state, clock_ms=clock_ms)
            return frames + self.assembler.complete_through(max(st.t_ms for st in states))

        return self._draining_subscription(PredictedObjects, topic, self.qos, on_raw)

    def discover_pose_topics(self, regex: str, release_s: float) -> PoseTopics:
        """Style ``pose``: the per-object topics, subscribed as :meth:`PoseTopics.discover` finds them."""
        self.pose_topics = PoseTopics(self._node, regex, self.subscribe, self._reject, release_s)
        return self.pose_topics

    def check_foreign_publishers(self, topic: str) -> None:
        """Publishers of another type on the odometry topic never reach us: say so (once per publisher)."""
        for info in self._node.get_publishers_info_by_topic(topic):
            if info.topic_type != "nav_msgs/msg/Odometry":
                # once per publisher endpoint (its node name may read differently while discovery runs)
                key = f"{topic}:{bytes(info.endpoint_gid).hex()}:{info.topic_type}"
                if key not in self._foreign_publishers:
                    self._foreign_publishers.add(key)
                    self._reject("wrong_message_type", f"node {info.node_name!r} publishes {info.topic_type} on "
                                 f"{topic}; expected nav_msgs/msg/Odometry (its messages are ignored)")
