"""Autoware's tracked objects as observations: the ``autoware`` input style, without ROS.

One topic, :data:`TRACKED_OBJECTS_TOPIC` = ``/perception/object_recognition/tracking/objects``, of
``autoware_perception_msgs/msg/TrackedObjects`` (:data:`TRACKED_OBJECTS_TYPE`; definitions vendored in
``third_party/autoware_perception_msgs``); one message per time step with every object of the frame.
:func:`tracked_object_states` reads a message object (rclpy's or rosbags', same attribute names) into
:class:`~cpt_predictor.formats.track_messages.ObjectState` values through the one decoder of every
input, :func:`~cpt_predictor.formats.track_messages.observed_state` (same stamp conversion, same yaw,
same checks as an ``odometry`` message):

* ``header.stamp`` / ``header.frame_id``: the stamp and frame of every object of the message (the
  consumer checks the frame, as for odometry: ``wrong_frame_id``);
* object id: ``object_id.uuid`` (``unique_identifier_msgs/UUID``, 16 bytes) as 32 lowercase hex
  characters (:func:`uuid_hex`), e.g. ``"000102030405060708090a0b0c0d0e0f"``;
* class: the label of the highest-probability entry of ``classification`` (the first of equals;
  a nan probability ranks lowest; an empty list is ``UNKNOWN``, as Autoware's
  ``getHighestProbLabel``);
* ``kinematics.pose_with_covariance.pose``: position x/y and the heading (yaw of the orientation);
* ``kinematics.twist_with_covariance.twist.linear``: the velocity in the object's body frame, as in
  ``nav_msgs/Odometry``: the speed is the norm of its x/y;
* covariances, acceleration, shape and existence probability are not read.

Which objects
-------------
Vehicles only by default, :data:`VEHICLE_LABELS`: ``CAR``, ``TRUCK``, ``BUS``, ``TRAILER``,
``MOTORCYCLE``, the labels Autoware's own ``map_based_prediction`` predicts as vehicles (road users
bound by the roundabout's right of way; the model is kinematic: positions, speeds, time gaps).  A
trailer has no driver of its own (its "decision" is its tractor's) but occupies the conflict zone
like one; pass ``classes=DRIVEN_LABELS`` to leave trailers out.  ``BICYCLE``, ``PEDESTRIAN``,
``ANIMAL``, ``UNKNOWN`` and the static labels are skipped and counted as ``not_a_vehicle``.

An object whose ``orientation_availability`` is ``UNAVAILABLE`` has no heading (its quaternion is
"empty"): skipped, counted as ``orientation_unavailable``.  With ``SIGN_UNKNOWN`` the heading is
known up to pi: it is turned by pi when the forward (body x) velocity is negative, so that the
object moves forwards (the speed, a norm, is unchanged); ``AVAILABLE`` is taken as it is.

An object that encodes no observation does not stop the others: its
:class:`~cpt_predictor.formats.track_messages.InputError` is collected (``bad_object_id`` for a UUID
that is not 16 bytes; ``non_finite_pose`` / ``non_finite_twist`` from ``observed_state``) for the
consumer to count by ``reason``; :func:`tracked_object_state` raises it.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Collection
from dataclasses import dataclass, field, replace
from typing import NamedTuple

from cpt_predictor.formats.track_messages import InputError, ObjectState, OdometryFields, observed_state

#: Topic and message type of the ``autoware`` input style.
TRACKED_OBJECTS_TOPIC = "/perception/object_recognition/tracking/objects"
TRACKED_OBJECTS_TYPE = "autoware_perception_msgs/msg/TrackedObjects"

#: ``autoware_perception_msgs/msg/ObjectClassification`` labels.
UNKNOWN, CAR, TRUCK, BUS, TRAILER, MOTORCYCLE, BICYCLE, PEDESTRIAN, ANIMAL = range(9)
HAZARD, OVER_DRIVABLE, UNDER_DRIVABLE = 9, 10, 11
#: Label -> its constant's name (for messages and reports).
LABEL_NAMES = {UNKNOWN: "UNKNOWN", CAR: "CAR", TRUCK: "TRUCK", BUS: "BUS", TRAILER: "TRAILER",
               MOTORCYCLE: "MOTORCYCLE", BICYCLE: "BICYCLE", PEDESTRIAN: "PEDESTRIAN", ANIMAL: "ANIMAL",
               HAZARD: "HAZARD", OVER_DRIVABLE: "OVER_DRIVABLE", UNDER_DRIVABLE: "UNDER_DRIVABLE"}
#: The classes read by default (see *Which objects*).
VEHICLE_LABELS = frozenset({CAR, TRUCK, BUS, TRAILER, MOTORCYCLE})
#: The vehicles with a driver of their own.
DRIVEN_LABELS = VEHICLE_LABELS - {TRAILER}

#: ``autoware_perception_msgs/msg/TrackedObjectKinematics.orientation_availability`` values.
ORIENTATION_UNAVAILABLE, ORIENTATION_SIGN_UNKNOWN, ORIENTATION_AVAILABLE = 0, 1, 2

#: Skip reasons (keys of :attr:`TrackedObjectsResult.skipped`).
SKIP_NOT_A_VEHICLE = "not_a_vehicle"
SKIP_ORIENTATION_UNAVAILABLE = "orientation_unavailable"
#: Length of an object id from its UUID.
UUID_BYTES = 16


@dataclass
class TrackedObjectsResult:
    """What a ``TrackedObjects`` message gave: the states, and the objects it did not give one for.

    ``labels[i]`` is the class of ``states[i]``; ``skipped`` counts the objects left out by reason
    (``not_a_vehicle``, ``orientation_unavailable``: valid input, not used); ``errors`` are the
    objects that encode no observation (count them by ``InputError.reason``).
    """

    states: list[ObjectState] = field(default_factory=list)
    labels: list[int] = field(default_factory=list)
    skipped: Counter[str] = field(default_factory=Counter)
    errors: list[InputError] = field(default_factory=list)


def uuid_hex(uuid: object) -> str:
    """A ``unique_identifier_msgs/UUID``'s 16 bytes (numpy uint8 array, bytes or ints) as 32 lowercase hex chars.

    :class:`InputError` ``bad_object_id`` for anything else.
    """
    try:
        raw = bytes(uuid)  # type: ignore[call-overload]
    except (TypeError, ValueError) as exc:
        raise InputError("bad_object_id", f"object UUID is not bytes: {exc}") from None
    if len(raw) != UUID_BYTES:
        raise InputError("bad_object_id", f"object UUID has {len(raw)} bytes, expected {UUID_BYTES}")
    return raw.hex()


class TrackedObjectFields(NamedTuple):
    """The fields of one ``TrackedObject`` the predictor reads (:func:`tracked_objects_fields`, or
    :func:`cpt_predictor.ros.cdr_fast.tracked_objects_fields` straight from CDR bytes)."""

    uuid: object  # object_id.uuid: 16 bytes (bytes, a numpy uint8 array or ints)
    classification: tuple[tuple[int, float], ...]  # (label, probability) of each ObjectClassification
    orientation_availability: int
    x: float  # kinematics.pose_with_covariance.pose.position
    y: float
    qx: float  # ... .pose.orientation
    qy: float
    qz: float
    qw: float
    vx: float  # kinematics.twist_with_covariance.twist.linear (body frame)
    vy: float


class TrackedObjectsFields(NamedTuple):
    """The fields of a ``TrackedObjects`` message the predictor reads: the header and each object's."""

    sec: int
    nanosec: int
    frame_id: str
    objects: list[TrackedObjectFields]


def tracked_object_fields(obj: object) -> TrackedObjectFields:
    """The :class:`TrackedObjectFields` of a ``TrackedObject`` message object (rclpy's or rosbags')."""
    kin = obj.kinematics  # type: ignore[attr-defined]
    pose, lin = kin.pose_with_covariance.pose, kin.twist_with_covariance.twist.linear
    pos, q = pose.position, pose.orientation
    return TrackedObjectFields(obj.object_id.uuid,  # type: ignore[attr-defined]
                               tuple((c.label, c.probability) for c in obj.classification),  # type: ignore[attr-defined]
                               kin.orientation_availability, pos.x, pos.y, q.x, q.y, q.z, q.w, lin.x, lin.y)


def tracked_objects_fields(msg: object) -> TrackedObjectsFields:
    """The :class:`TrackedObjectsFields` of a ``TrackedObjects`` message object (rclpy's or rosbags')."""
    h = msg.header  # type: ignore[attr-defined]
    return TrackedObjectsFields(int(h.stamp.sec), int(h.stamp.nanosec), h.frame_id,
                                [tracked_object_fields(o) for o in msg.objects])  # type: ignore[attr-defined]


def _rank(probability: object) -> float:
    p = float(probability)  # type: ignore[arg-type]
    return -math.inf if math.isnan(p) else p


def highest_probability_label(classification: object) -> int:
    """The label of the most probable entry of an ``ObjectClassification[]`` (first of equals; empty: UNKNOWN).

    Entries are message objects (``label``, ``probability``) or (label, probability) pairs.
    """
    best, best_p = UNKNOWN, -math.inf
    for c in classification:  # type: ignore[attr-defined]
        label, probability = c if isinstance(c, tuple) else (c.label, c.probability)
        p = _rank(probability)
        if p > best_p:
            best, best_p = int(label), p
    return best


def tracked_object_state(obj: object, sec: int, nanosec: int, frame_id: str) -> ObjectState:
    """The observation of one ``TrackedObject`` (a message object or its :class:`TrackedObjectFields`) stamped
    ``(sec, nanosec)`` in ``frame_id`` (its message's header).

    Its class and orientation availability are not looked at (:func:`tracked_object_states` does);
    :class:`InputError` as in the module docstring.
    """
    f = obj if isinstance(obj, TrackedObjectFields) else tracked_object_fields(obj)
    oid = uuid_hex(f.uuid)
    state = observed_state(OdometryFields(sec, nanosec, frame_id, oid, f.x, f.y, f.qx, f.qy, f.qz, f.qw, f.vx, f.vy),
                           oid)
    if int(f.orientation_availability) == ORIENTATION_SIGN_UNKNOWN and float(f.vx) < 0.0:
        heading = state.heading + math.pi if state.heading <= 0.0 else state.heading - math.pi
        state = replace(state, heading=heading)
    return state


def tracked_object_states(msg: object, classes: Collection[int] = VEHICLE_LABELS) -> TrackedObjectsResult:
    """The observations of the objects of class ``classes`` in a ``TrackedObjects`` message (module docstring).

    ``msg``: a message object (rclpy's or rosbags') or its :class:`TrackedObjectsFields`.
    """
    m = msg if isinstance(msg, TrackedObjectsFields) else tracked_objects_fields(msg)
    out = TrackedObjectsResult()
    for obj in m.objects:
        label = highest_probability_label(obj.classification)
        if label not in classes:
            out.skipped[SKIP_NOT_A_VEHICLE] += 1
            continue
        if int(obj.orientation_availability) == ORIENTATION_UNAVAILABLE:
            out.skipped[SKIP_ORIENTATION_UNAVAILABLE] += 1
            continue
        try:
            state = tracked_object_state(obj, m.sec, m.nanosec, m.frame_id)
        except InputError as exc:
            out.errors.append(exc)
            continue
        out.states.append(state)
        out.labels.append(label)
    return out
