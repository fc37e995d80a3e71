"""Tracked-object message conventions (track_messages, ros.messages) and the predictions document."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.formats import track_messages as tm
from cpt_predictor.formats.prediction_document import (
    PAIR_FIELDS,
    PredictionDocumentError,
    parse_predictions_document,
    predictions_document,
    predictions_table,
)

angles = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)
speeds = st.floats(min_value=-40, max_value=40, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(angles)
def test_yaw_quaternion_round_trip(psi):
    q = tm.yaw_quaternion(psi)
    assert np.isclose(sum(float(c) ** 2 for c in q), 1.0)
    back = float(tm.quaternion_yaw(*q))
    assert math.isclose(math.remainder(back - psi, 2 * math.pi), 0.0, abs_tol=1e-12)


def test_quaternion_yaw_ignores_scale_and_rejects_zero():
    x, y, z, w = tm.yaw_quaternion(0.7)
    assert math.isclose(float(tm.quaternion_yaw(3 * x, 3 * y, 3 * z, 3 * w)), 0.7, abs_tol=1e-12)
    with pytest.raises(ValueError, match="quaternion"):
        tm.quaternion_yaw(0, 0, 0, 0)
    with pytest.raises(ValueError, match="quaternion"):
        tm.quaternion_yaw(0, 0, float("nan"), 1)


@settings(max_examples=200, deadline=None)
@given(speeds, speeds, angles)
def test_body_velocity_round_trip(vx, vy, psi):
    f, lat = tm.body_velocity(vx, vy, psi)
    assert math.isclose(math.hypot(f, lat), math.hypot(vx, vy), rel_tol=1e-12, abs_tol=1e-12)
    bx, by = tm.world_velocity(f, lat, psi)
    assert math.isclose(bx, vx, abs_tol=1e-9) and math.isclose(by, vy, abs_tol=1e-9)


def test_body_velocity_is_rep105_child_frame():
    # heading north (+y), moving north at 5 m/s and drifting east at 1 m/s: forward 5, lateral -1 (right)
    f, lat = tm.body_velocity(1.0, 5.0, math.pi / 2)
    assert math.isclose(f, 5.0) and math.isclose(lat, -1.0)


def test_stamps_round_trip_and_epoch():
    ms = np.array([0, 100, 12_345, 300_800, 10**10])
    ns = tm.stamp_ns(ms)
    assert ns.tolist() == [tm.STAMP_EPOCH_NS + m * 1_000_000 for m in ms.tolist()]
    sec, nsec = tm.stamp_sec_nanosec(ns)
    assert np.all((nsec >= 0) & (nsec < 1_000_000_000))
    assert tm.stamp_ms(sec, nsec).tolist() == ms.tolist()
    assert int(tm.stamp_ms(0, 100_499_999)) == 100 and int(tm.stamp_ms(0, 100_500_000)) == 101
    with pytest.raises(ValueError, match="negative"):
        tm.stamp_sec_nanosec(tm.stamp_ns([-5]))
    with pytest.raises(ValueError, match="finite"):
        tm.stamp_ns([float("nan")])


def test_topic_names_are_valid_ros_names_and_parse_back():
    from rclpy.validate_topic_name import validate_topic_name

    for tid in (0, 7, 123456):
        topic = tm.pose_topic(tid)
        validate_topic_name(topic)  # raises on an invalid name (e.g. a token starting with a digit)
        assert tm.track_id_from_pose_topic(topic) == tid
    validate_topic_name(tm.ODOMETRY_TOPIC)
    validate_topic_name(tm.PREDICTIONS_TOPIC)
    for bad in ("/tracked_objects/12/pose", "/tracked_objects/track_x/pose", "/tracked_objects/track_3/odom"):
        with pytest.raises(ValueError, match="pose topic"):
            tm.track_id_from_pose_topic(bad)
    with pytest.raises(ValueError):
        tm.pose_topic(-1)


def test_child_frame_ids():
    assert tm.child_frame_id(42) == "42"
    assert tm.track_id_from_child_frame("42") == 42
    for bad in ("", "car_3", "-4", "4.0", " 4"):
        with pytest.raises(ValueError, match="child_frame_id"):
            tm.track_id_from_child_frame(bad)


def test_odometry_and_pose_messages_round_trip():
    from message_support import pose_message, state_from_odometry, state_from_pose

    from cpt_predictor.ros.messages import odometry_message

    msg = odometry_message(17, int(tm.stamp_ns(12_300)), 1.5, -2.25, 2.0, -3.0, 1.0)
    assert msg.header.frame_id == "map" and msg.child_frame_id == "17"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 300_000_000)
    f, lat = tm.body_velocity(-3.0, 1.0, 2.0)
    assert math.isclose(msg.twist.twist.linear.x, f) and math.isclose(msg.twist.twist.linear.y, lat)
    s = state_from_odometry(msg)
    assert (s.track_id, s.timestamp_ms, s.frame_id) == (17, 12_300, "map")
    assert np.allclose([s.x, s.y, s.psi_rad, s.vx, s.vy], [1.5, -2.25, 2.0, -3.0, 1.0], atol=1e-12)
    p = state_from_pose(pose_message(int(tm.stamp_ns(100)), 3.0, 4.0, -1.0), 5)
    assert (p.track_id, p.timestamp_ms, p.vx, p.vy) == (5, 100, None, None)
    assert np.allclose([p.x, p.y, p.psi_rad], [3.0, 4.0, -1.0])


def test_state_from_bad_messages_names_the_problem():
    from message_support import state_from_odometry

    from cpt_predictor.ros.messages import odometry_message

    msg = odometry_message(3, 0, 1.0, 2.0, 0.5, 1.0, 0.0)
    msg.pose.pose.position.y = float("inf")
    with pytest.raises(ValueError, match="position.y"):
        state_from_odometry(msg)
    msg = odometry_message(3, 0, 1.0, 2.0, 0.5, 1.0, 0.0)
    msg.twist.twist.linear.x = float("nan")
    with pytest.raises(ValueError, match="linear.x"):
        state_from_odometry(msg)
    msg = odometry_message(3, 0, 1.0, 2.0, 0.5, 1.0, 0.0)
    msg.pose.pose.orientation.w = 0.0
    msg.pose.pose.orientation.z = 0.0
    with pytest.raises(ValueError, match="quaternion"):
        state_from_odometry(msg)
    msg = odometry_message(3, 0, 1.0, 2.0, 0.5, 1.0, 0.0)
    msg.child_frame_id = "base_link"
    with pytest.raises(ValueError, match="base_link"):
        state_from_odometry(msg)


def test_message_class_resolves_type_names():
    from nav_msgs.msg import Odometry

    from cpt_predictor.ros.message_types import message_class

    assert message_class("nav_msgs/msg/Odometry") is Odometry
    assert message_class("nav_msgs/Odometry") is Odometry
    for bad in ("no_such_pkg/msg/X", "nav_msgs/msg/NoSuch", "Odometry"):
        with pytest.raises(LookupError):
            message_class(bad)


def _pair(**kw):
    p = dict(
        zone_id="ft_entry_2", target_id=3, interacting_id=7, timestamp_ms=1200, p_pass=0.8, p_yield=0.2,
        v_pass=1.25, v_yield=0.5, p_interacting_yields=0.6, ttc_target=2.0, ttc_interacting=3.5,
        s_target=-5.0, s_interacting=-10.0, decision="pass",
    )
    p.update(kw)
    return p


def test_predictions_document_round_trip():
    text = predictions_document(1.2, [_pair(), _pair(target_id=4, ttc_target=float("inf"), decision="yield")])
    assert "\n" not in text
    doc = parse_predictions_document(text)
    assert doc["schema"] == "cpt_predictor/predictions" and doc["version"] == 2 and doc["frame_id"] == "map"
    assert doc["stamp"] == 1.2 and len(doc["pairs"]) == 2
    assert doc["pairs"][0] == _pair()
    assert doc["pairs"][1]["ttc_target"] is None  # non-finite -> null
    assert set(doc["pairs"][0]) == set(PAIR_FIELDS)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{nope", "not JSON"),
        ("[1, 2]", "JSON object"),
        ('{"schema": "other", "version": 1}', "schema"),
        (json.dumps({"schema": "cpt_predictor/predictions", "version": 3}), "version"),
        (json.dumps({"schema": "cpt_predictor/predictions", "version": 1, "stamp": "x"}), "stamp"),
        (json.dumps({"schema": "cpt_predictor/predictions", "version": 1, "stamp": 1, "frame_id": "map",
                     "pairs": {}}), "pairs must be a list"),
        (json.dumps({"schema": "cpt_predictor/predictions", "version": 1, "stamp": 1, "frame_id": "map",
                     "pairs": [{k: v for k, v in _pair().items() if k != "p_pass"}]}), r"pairs\[0\]: missing p_pass"),
        (json.dumps({"schema": "cpt_predictor/predictions", "version": 1, "stamp": 1, "frame_id": "map",
                     "pairs": [_pair(decision="maybe")]}), "decision"),
        (json.dumps({"schema": "cpt_predictor/predictions", "version": 1, "stamp": 1, "frame_id": "map",
                     "pairs": [_pair(target_id=1.5)]}), "target_id"),
        (json.dumps({"schema": "cpt_predictor/predictions", "version": 1, "stamp": 1, "frame_id": "map",
                     "pairs": [_pair(p_pass="high")]}), "p_pass"),
    ],
)
def test_parse_rejects_malformed_documents(text, match):
    with pytest.raises(PredictionDocumentError, match=match):
        parse_predictions_document(text)


def test_build_rejects_incomplete_pairs():
    with pytest.raises(KeyError, match="decision"):
        predictions_document(0.0, [{k: v for k, v in _pair().items() if k != "decision"}])
    with pytest.raises(ValueError, match="decision"):
        predictions_document(0.0, [_pair(decision="PASS")])


def test_predictions_table_rows_sorted_and_readable():
    doc = parse_predictions_document(
        predictions_document(3.4, [_pair(target_id=9, p_pass=0.123456), _pair(target_id=2, decision="yield")])
    )
    lines = predictions_table(doc)
    assert lines[0].startswith("stamp 3.400 s") and "2 pairs" in lines[0]
    assert "P(pass)" in lines[1] and "TTC_T" in lines[1]
    assert lines[2].split()[1] == "2" and "yield" in lines[2]
    assert lines[3].split()[1] == "9" and "PASS" in lines[3] and "0.123" in lines[3]
    assert predictions_table(parse_predictions_document(predictions_document(0.5, []))) == [
        "stamp 0.500 s  frame map  0 pairs"
    ]


def test_echo_listens_to_the_nodes_predictions_topic_by_default():
    from cpt_predictor.cli import build_parser

    args = build_parser().parse_args(["echo"])
    assert args.topic == "/cpt_predictor/predictions" == tm.PREDICTIONS_TOPIC
    args = build_parser().parse_args(["replay", "b", "--remap", "/a:=/b", "--remap", "/clock:=/c", "--no-clock"])
    assert args.remap == ["/a:=/b", "/clock:=/c"] and args.clock is False and args.rate == 1.0
