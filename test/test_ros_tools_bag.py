"""``cpt-predictor bag``: track file -> rosbag2, read back with rosbags + rclpy deserialization."""

import time

import numpy as np
import pytest
import yaml
from ros_tools_support import run_cli, small_table
from rosbags.rosbag2 import Reader

from cpt_predictor.data.tracks import read_tracks, write_tracks
from cpt_predictor.formats.track_messages import ODOMETRY_TOPIC, pose_topic, track_id_from_pose_topic


def _installed_type_hash(msgtype: str) -> str:
    """The RIHS01 hash rosidl generated for the installed message (its share/<pkg>/msg/<Name>.json)."""
    import json
    import sys
    from pathlib import Path

    pkg, _, name = msgtype.split("/")
    path = Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.json"  # the venv's ROS install prefix
    if not path.is_file():
        pytest.skip(f"no installed type description at {path}")
    hashes = json.loads(path.read_text())["type_hashes"]
    return next(h["hash_string"] for h in hashes if h["type_name"] == msgtype)


def _read_back(bag):
    from geometry_msgs.msg import PoseStamped
    from message_support import state_from_odometry, state_from_pose
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    rows = []
    with Reader(bag) as reader:
        conns = reader.connections
        for conn, t_ns, data in reader.messages():
            if conn.msgtype == "nav_msgs/msg/Odometry":
                s = state_from_odometry(deserialize_message(data, Odometry))
            else:
                s = state_from_pose(deserialize_message(data, PoseStamped), track_id_from_pose_topic(conn.topic))
            rows.append((t_ns, s))
    return conns, rows


@pytest.mark.timeout(60)
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
@pytest.mark.parametrize("style", ["odometry", "pose"])
def test_bag_round_trip(tmp_path, storage, style):
    csv = tmp_path / "vehicle_tracks_000.csv"
    write_tracks(small_table(), csv)
    table = read_tracks(csv)  # the values as the CSV holds them
    bag = tmp_path / "bag"
    r = run_cli("bag", "--tracks", str(csv), "--out", str(bag), "--storage", storage, "--style", style)
    assert r.returncode == 0, r.stderr
    assert f"{len(table)} messages" in r.stdout

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == storage and meta["message_count"] == len(table)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == int(table.timestamp_ms.min()) * 1_000_000
    assert meta["duration"]["nanoseconds"] == int(np.ptp(table.timestamp_ms)) * 1_000_000
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    msgtype = "nav_msgs/msg/Odometry" if style == "odometry" else "geometry_msgs/msg/PoseStamped"
    want_topics = {ODOMETRY_TOPIC} if style == "odometry" else {pose_topic(i) for i in table.track_ids()}
    assert set(topics) == want_topics
    for t in topics.values():  # readable by ROS 2 tools: the installed Jazzy type's hash
        assert t["topic_metadata"]["type"] == msgtype
        assert t["topic_metadata"]["type_description_hash"] == _installed_type_hash(msgtype)

    conns, rows = _read_back(bag)
    assert len(rows) == len(table)
    stamps = [t for t, _ in rows]
    assert stamps == sorted(stamps)  # timestamp order
    for t_ns, s in rows:
        assert t_ns == s.timestamp_ms * 1_000_000 and s.frame_id == "map"  # bag time = header stamp
    got = sorted((s.track_id, s.timestamp_ms, s.x, s.y, s.psi_rad, s.vx, s.vy) for _, s in rows)
    ids = np.array([g[:2] for g in got])
    assert np.array_equal(ids[:, 0], table.track_id) and np.array_equal(ids[:, 1], table.timestamp_ms)
    vals = np.array([g[2:5] for g in got], dtype=float)
    assert np.allclose(vals, np.column_stack([table.x, table.y, table.psi_rad]), rtol=0, atol=1e-9)
    if style == "odometry":
        vel = np.array([g[5:] for g in got], dtype=float)
        assert np.allclose(vel, np.column_stack([table.vx, table.vy]), rtol=0, atol=1e-9)
    else:
        assert all(g[5] is None for g in got)


def test_bag_refuses_existing_output_and_bad_csv(tmp_path):
    csv = tmp_path / "t.csv"
    write_tracks(small_table(1, 3), csv)
    (tmp_path / "exists").mkdir()
    r = run_cli("bag", "--tracks", str(csv), "--out", str(tmp_path / "exists"))
    assert r.returncode == 1 and "exists already" in r.stderr
    lines = csv.read_text().splitlines()
    cells = lines[2].split(",")
    cells[8] = "nan"  # psi_rad of the second row (file line 3)
    lines[2] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    r = run_cli("bag", "--tracks", str(csv), "--out", str(tmp_path / "b2"))
    assert r.returncode == 1 and "t.csv:3" in r.stderr
    assert not (tmp_path / "b2").exists()


@pytest.mark.timeout(120)
def test_bag_of_a_full_recording_is_fast(tmp_path):
    from cpt_predictor.ros.bag_writer import write_track_bag

    table = small_table(n_tracks=100, steps=300)  # 30 000 rows, like an FT track file
    started = time.perf_counter()
    s = write_track_bag(table, tmp_path / "big", storage="sqlite3", style="odometry")
    elapsed = time.perf_counter() - started
    assert s.messages == 30_000 and s.topics == 1
    # ~2 s on an idle core; the bound leaves room for a loaded machine and still catches a per-message
    # slow path (minutes)
    assert elapsed < 30.0, f"30k rows took {elapsed:.1f} s"


@pytest.mark.timeout(60)
def test_bag_in_the_autoware_style_holds_one_tracked_objects_per_stamp(tmp_path):
    """``bag --style autoware``: TrackedObjects per stamp, read back by the node's decoder to the track rows."""
    pytest.importorskip("autoware_perception_msgs.msg", reason="the interface packages are not sourced")
    from cpt_predictor.formats.autoware import TRACKED_OBJECTS_TOPIC, tracked_object_states
    from cpt_predictor.ros.custom_types import typestore

    csv = tmp_path / "vehicle_tracks_000.csv"
    write_tracks(small_table(), csv)
    table = read_tracks(csv)
    bag = tmp_path / "bag"
    r = run_cli("bag", "--tracks", str(csv), "--out", str(bag), "--style", "autoware")
    assert r.returncode == 0, r.stderr
    stamps = sorted(set(table.timestamp_ms.tolist()))
    assert f"{len(stamps)} messages" in r.stdout
    ts = typestore()
    got = []
    with Reader(bag) as reader:
        for conn, t_ns, data in reader.messages():
            assert conn.topic == TRACKED_OBJECTS_TOPIC
            res = tracked_object_states(ts.deserialize_cdr(data, conn.msgtype))
            assert not res.errors and not res.skipped
            got += [(int(s.object_id, 16), s.t_ms, s.x, s.y, s.heading) for s in res.states]
            assert all(s.t_ms * 1_000_000 == t_ns for s in res.states)
    got.sort()
    assert [g[:2] for g in got] == sorted(zip(table.track_id.tolist(), table.timestamp_ms.tolist(), strict=True))
    want = sorted(zip(table.track_id.tolist(), table.timestamp_ms.tolist(), table.x.tolist(), table.y.tolist(),
                      table.psi_rad.tolist(), strict=True))
    assert np.allclose(np.array(got, dtype=float), np.array(want, dtype=float), rtol=0, atol=1e-9)
