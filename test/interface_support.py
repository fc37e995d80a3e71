"""Helpers of test_interface_*: sample messages of the workspace's interface packages, and rclpy processes.

The rclpy classes of ``cpt_predictor_msgs`` / ``autoware_perception_msgs`` are importable only in a
process started with the install space on its paths (``ros_tools_support.ros_env``, as
``scripts/ros_env.sh`` does), so the message builders run in child processes of this script::

    python test/interface_support.py publish   PREFIX TIMEOUT            # both messages once, then wait
    python test/interface_support.py subscribe PREFIX OUT.json TIMEOUT   # until both came, then write OUT.json
    python test/interface_support.py write-bag BAG PREFIX OUT.json STORAGE   # a rosbag2 of both (custom_types)

Topics: ``PREFIX/predictions`` (PairPredictionArray) and ``PREFIX/objects`` (TrackedObjects).  The
JSON files hold :func:`to_plain` of the messages (NaN as the string ``"nan"``) and, for
``subscribe``, where each received message differs from :func:`sample_messages` (empty: nowhere).
Values, not CDR bytes, are compared: rclpy's serializer leaves alignment padding uninitialized, so
two serializations of one message may differ in their padding bytes.
"""

from __future__ import annotations

import array
import dataclasses
import json
import math
import sys
import time
from typing import Any

import numpy as np

PREDICTIONS = "cpt_predictor_msgs/msg/PairPredictionArray"
OBJECTS = "autoware_perception_msgs/msg/TrackedObjects"
STAMP = (12, 300_000_000)  # 12.3 s


def topics(prefix: str) -> dict[str, str]:
    """Topic -> message type of the two sample messages."""
    return {f"{prefix}/predictions": PREDICTIONS, f"{prefix}/objects": OBJECTS}


def sample_predictions() -> Any:
    """A PairPredictionArray: an ego pair with two modes, and a pair without conditionals, modes or TTC."""
    from cpt_predictor_msgs.msg import PairPrediction, PairPredictionArray, PredictedMode

    msg = PairPredictionArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = STAMP
    msg.header.frame_id = "map"
    k = np.arange(1, 31)
    modes = [
        PredictedMode(decision=PredictedMode.DECISION_PASS, probability=0.81, dt=0.1,
                      x=(100.0 + 0.8 * k).tolist(), y=(-20.0 + 0.1 * k).tolist(), s=(-8.0 + 0.81 * k).tolist()),
        PredictedMode(decision=PredictedMode.DECISION_YIELD, probability=0.19, dt=0.1,
                      x=(100.0 + 0.3 * k).tolist(), y=(-20.0 + 0.05 * k).tolist(), s=(-8.0 + 0.3 * k).tolist()),
    ]
    ego = PairPrediction(
        zone_id="ra_entry_3", target_id="12", interacting_id="ego", timestamp_ms=12300, p_pass=0.81, p_yield=0.19,
        v_pass=1.25, v_yield=-0.4, p_interacting_yields=0.6, ttc_target=2.1, ttc_interacting=3.4,
        s_target=-8.0, s_interacting=-15.2, decision=PairPrediction.DECISION_PASS,
        p_pass_if_ego_yields=0.93, p_pass_if_ego_continues=0.12, modes=modes)
    other = PairPrediction(
        zone_id="17", target_id="5", interacting_id="9", timestamp_ms=12300, p_pass=0.3, p_yield=0.7,
        v_pass=-2.0, v_yield=-0.5, p_interacting_yields=0.2, ttc_target=math.nan, ttc_interacting=60.0,
        s_target=-30.5, s_interacting=-4.0, decision=PairPrediction.DECISION_YIELD,
        p_pass_if_ego_yields=math.nan, p_pass_if_ego_continues=math.nan)
    msg.pairs = [ego, other]
    return msg


def sample_objects() -> Any:
    """A TrackedObjects of two objects (a car and a truck-or-car), every nested field set."""
    from autoware_perception_msgs.msg import ObjectClassification, Shape, TrackedObject, TrackedObjects
    from geometry_msgs.msg import Point32

    msg = TrackedObjects()
    msg.header.stamp.sec, msg.header.stamp.nanosec = STAMP
    msg.header.frame_id = "map"
    for i in range(2):
        o = TrackedObject()
        o.object_id.uuid = np.arange(16, dtype=np.uint8) + 16 * i
        o.existence_probability = 0.875 - 0.125 * i  # float32: exact binary fractions
        o.classification = [ObjectClassification(label=ObjectClassification.CAR, probability=0.75),
                            ObjectClassification(label=ObjectClassification.TRUCK, probability=0.25)][: i + 1]
        kin = o.kinematics
        kin.pose_with_covariance.pose.position.x = 1000.0 + 5 * i
        kin.pose_with_covariance.pose.position.y = -50.0 - i
        kin.pose_with_covariance.pose.orientation.z = math.sin(0.3 * (i + 1))
        kin.pose_with_covariance.pose.orientation.w = math.cos(0.3 * (i + 1))
        kin.pose_with_covariance.covariance = np.linspace(0.0, 3.5, 36)
        kin.twist_with_covariance.twist.linear.x = 7.5 + i
        kin.twist_with_covariance.twist.angular.z = 0.05
        kin.acceleration_with_covariance.accel.linear.x = -0.4
        kin.orientation_availability = kin.AVAILABLE
        kin.is_stationary = bool(i)
        o.shape.type = Shape.BOUNDING_BOX if i == 0 else Shape.POLYGON
        o.shape.dimensions.x, o.shape.dimensions.y, o.shape.dimensions.z = 4.5, 1.8, 1.5
        if i:
            o.shape.footprint.points = [Point32(x=2.0, y=1.0), Point32(x=-2.0, y=1.0), Point32(x=-2.0, y=-1.0)]
        msg.objects.append(o)
    return msg


def sample_messages() -> dict[str, Any]:
    """Message type -> its sample message."""
    return {PREDICTIONS: sample_predictions(), OBJECTS: sample_objects()}


def to_plain(value: Any) -> Any:
    """A message (rclpy's or rosbags') as JSON-able dicts and lists; NaN becomes ``"nan"``."""
    if hasattr(value, "get_fields_and_field_types"):  # rclpy
        return {k: to_plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value):  # rosbags
        return {f.name: to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if not str(f.type).startswith("ClassVar")}  # not the constants, nor __msgtype__
    if isinstance(value, (list, tuple, array.array, np.ndarray, bytes)):
        return [to_plain(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


def assert_plain_equal(a: Any, b: Any, where: str = "msg") -> None:
    """``a == b`` for :func:`to_plain` values, floats to 1e-12 relative (both "nan" counts as equal)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{where}: fields {list(a)} != {b!r:.300}"
        for k in a:
            assert_plain_equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{where}: {a!r:.300} != {b!r:.300}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_plain_equal(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and not isinstance(b, str):
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12), f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _qos(durability: str) -> Any:
    """Reliable, keep-last 10; the publisher transient-local, the subscriber volatile (matches any publisher)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy[durability])


def _publish(prefix: str, timeout: float) -> int:
    """Publish both samples once every publisher has a subscriber; stay until they left (or ``timeout``)."""
    import rclpy
    from rclpy.duration import Duration

    from cpt_predictor.ros.message_types import message_class

    rclpy.init()
    try:
        node = rclpy.create_node("interface_publisher")
        msgs = sample_messages()
        pubs = [(node.create_publisher(message_class(t), topic, _qos("TRANSIENT_LOCAL")), msgs[t])
                for topic, t in topics(prefix).items()]
        deadline = time.monotonic() + timeout
        while any(p.get_subscription_count() == 0 for p, _ in pubs):
            if time.monotonic() > deadline:
                print("no subscriber", file=sys.stderr)
                return 1
            time.sleep(0.05)
        for p, m in pubs:
            p.publish(m)
        print("published", flush=True)
        for p, _ in pubs:
            p.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
        while any(p.get_subscription_count() > 0 for p, _ in pubs) and time.monotonic() < deadline:
            time.sleep(0.05)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


def _subscribe(prefix: str, out: str, timeout: float) -> int:
    """Receive one message per topic (raw CDR), compare it with the sample's bytes, write the JSON report."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import deserialize_message

    from cpt_predictor.ros.message_types import message_class

    rclpy.init()
    try:
        node = rclpy.create_node("interface_subscriber")
        expected = sample_messages()
        got: dict[str, dict[str, Any]] = {}

        def make(topic: str, msgtype: str):
            cls = message_class(msgtype)

            def cb(raw: bytes) -> None:
                plain = to_plain(deserialize_message(raw, cls))
                try:
                    assert_plain_equal(plain, to_plain(expected[msgtype]))
                    mismatch = ""
                except AssertionError as exc:
                    mismatch = str(exc)
                got.setdefault(topic, {"type": msgtype, "mismatch": mismatch, "plain": plain})
            return cls, cb

        subs = []
        for topic, msgtype in topics(prefix).items():
            cls, cb = make(topic, msgtype)
            subs.append(node.create_subscription(cls, topic, cb, _qos("VOLATILE"), raw=True))
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        print("ready", flush=True)
        deadline = time.monotonic() + timeout
        while len(got) < len(subs) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        with open(out, "w") as f:
            json.dump(got, f)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0 if len(got) == len(subs) else 1


def _write_bag(bag: str, prefix: str, out: str, storage: str = "sqlite3") -> int:
    """A rosbag2 of the two samples, serialized by rclpy, described by the bag tools' typestore."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import Writer

    from cpt_predictor.ros.bag_writer import STORAGES, offered_qos
    from cpt_predictor.ros.custom_types import typestore

    store = typestore()
    msgs = sample_messages()
    t_ns = STAMP[0] * 10**9 + STAMP[1]
    with Writer(bag, version=Writer.VERSION_LATEST, storage_plugin=STORAGES[storage]) as writer:
        for i, (topic, msgtype) in enumerate(topics(prefix).items()):
            conn = writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=[offered_qos(10)])
            writer.write(conn, t_ns + i * 50_000_000, serialize_message(msgs[msgtype]))
    with open(out, "w") as f:
        json.dump({t: to_plain(m) for t, m in msgs.items()}, f)
    return 0


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "publish":
        sys.exit(_publish(args[0], float(args[1])))
    if cmd == "subscribe":
        sys.exit(_subscribe(args[0], args[1], float(args[2])))
    if cmd == "write-bag":
        sys.exit(_write_bag(*args))
    sys.exit(f"unknown command {cmd!r}")
