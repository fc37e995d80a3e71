"""rosbags and the bag tools with the workspace's types (cpt_predictor.ros.custom_types): the registered
definitions hash like rosidl's, a bag of a PairPredictionArray and an Autoware TrackedObjects written
from rclpy's bytes reads back equal, and `cpt-predictor replay` plays it to an rclpy subscriber."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from interface_support import OBJECTS, PREDICTIONS, STAMP, assert_plain_equal, to_plain, topics
from node_support import CLI_EXE, Processes
from ros_tools_support import INTERFACES, ROOT, ros_env, unique_prefix
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from cpt_predictor.ros import custom_types
from cpt_predictor.ros.custom_types import PACKAGES, typestore

SUPPORT = str(Path(__file__).with_name("interface_support.py"))


def _require_build():
    if not (INTERFACES / "lib").is_dir():
        pytest.fail(f"the interface packages are not built ({INTERFACES} is missing): run scripts/bootstrap.sh")


def _rosidl_hash(msgtype: str) -> str:
    pkg, _, name = msgtype.split("/")
    doc = json.loads((INTERFACES / "share" / pkg / "msg" / f"{name}.json").read_text())
    return next(h["hash_string"] for h in doc["type_hashes"] if h["type_name"] == msgtype)


def _write_bag(tmp_path: Path, prefix: str, storage: str = "sqlite3") -> tuple[Path, dict]:
    bag, out = tmp_path / "bag", tmp_path / "written.json"
    r = subprocess.run([sys.executable, SUPPORT, "write-bag", str(bag), prefix, str(out), storage], cwd=ROOT,
                       env=ros_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    return bag, json.loads(out.read_text())


def test_every_message_of_both_packages_is_registered_with_rosidls_hash():
    _require_build()
    store = typestore()
    for package, src in PACKAGES.items():
        names = sorted(p.stem for p in (ROOT / src / "msg").glob("*.msg"))
        assert names, package
        for name in names:
            msgtype = f"{package}/msg/{name}"
            assert store.hash_rihs01(msgtype) == _rosidl_hash(msgtype), msgtype
    assert len(store.fielddefs) > len(get_typestore(Stores.ROS2_JAZZY).fielddefs)


def test_definitions_come_from_the_install_space_without_the_source_tree(tmp_path, monkeypatch):
    _require_build()
    repo_types = custom_types.custom_types()
    monkeypatch.setattr(custom_types, "_REPO", tmp_path)  # no msgs/, no third_party/ there
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path}:{INTERFACES}")
    custom_types.custom_types.cache_clear()
    try:
        assert custom_types.msg_dir("cpt_predictor_msgs") == INTERFACES / "share" / "cpt_predictor_msgs" / "msg"
        assert custom_types.custom_types() == repo_types
        monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
        with pytest.raises(LookupError, match="no .msg files of autoware_perception_msgs"):
            custom_types.msg_dir("autoware_perception_msgs")
    finally:
        custom_types.custom_types.cache_clear()
    with pytest.raises(LookupError, match="not one of"):
        custom_types.msg_dir("std_msgs")


@pytest.mark.timeout(180)
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_round_trip_of_both_types(tmp_path, storage):
    _require_build()
    prefix = unique_prefix()
    bag, written = _write_bag(tmp_path, prefix, storage)
    store = typestore()
    seen = {}
    with Reader(bag) as reader:
        for conn in reader.connections:
            assert conn.msgtype == topics(prefix)[conn.topic]
            assert conn.digest == _rosidl_hash(conn.msgtype)  # metadata.yaml's type_description_hashes
            assert conn.msgdef.data.strip()
        for conn, t_ns, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            assert_plain_equal(to_plain(msg), written[conn.msgtype], conn.msgtype)
            again = store.deserialize_cdr(store.serialize_cdr(msg, conn.msgtype), conn.msgtype)
            assert_plain_equal(to_plain(again), written[conn.msgtype], conn.msgtype)
            seen[conn.msgtype] = t_ns
    assert seen == {PREDICTIONS: STAMP[0] * 10**9 + STAMP[1], OBJECTS: STAMP[0] * 10**9 + STAMP[1] + 50_000_000}
    pairs = written[PREDICTIONS]["pairs"]
    assert len(pairs) == 2 and len(pairs[0]["modes"]) == 2 and pairs[1]["p_pass_if_ego_yields"] == "nan"
    assert len(written[OBJECTS]["objects"]) == 2


@pytest.mark.timeout(240)
def test_replay_plays_the_typed_bag_to_a_subscriber(tmp_path):
    _require_build()
    prefix = unique_prefix()
    bag, _ = _write_bag(tmp_path, prefix)
    env = ros_env()
    out = tmp_path / "received.json"
    procs = Processes(tmp_path, env)
    try:
        procs.start("subscriber", [sys.executable, SUPPORT, "subscribe", prefix, str(out), "150"])
        procs.start("replay", [*CLI_EXE, "replay", str(bag), "--no-clock", "--wait-subscribers", "120"])
        assert procs.wait("replay", 180) == 0, procs.output("replay")[1][-3000:]
        assert procs.wait("subscriber", 60) == 0, procs.output("subscriber")[1][-3000:]
    finally:
        procs.kill_all()
    assert "replayed 2 messages on 2 topic(s)" in procs.output("replay")[1]
    got = json.loads(out.read_text())
    assert set(got) == set(topics(prefix))
    assert all(not v["mismatch"] for v in got.values()), {t: v["mismatch"] for t, v in got.items()}
