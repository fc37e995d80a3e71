"""The workspace's interface packages in real rclpy processes: a PairPredictionArray and an Autoware
TrackedObjects go from one process to another and arrive equal (every field)."""

import json
import sys
from pathlib import Path

import pytest
from interface_support import OBJECTS, PREDICTIONS, topics
from node_support import Processes
from ros_tools_support import INTERFACES, ros_env, unique_prefix

SUPPORT = str(Path(__file__).with_name("interface_support.py"))


def _require_build():
    if not (INTERFACES / "lib").is_dir():
        pytest.fail(f"the interface packages are not built ({INTERFACES} is missing): run scripts/bootstrap.sh")


@pytest.mark.timeout(180)
def test_typed_messages_cross_processes(tmp_path):
    _require_build()
    env = ros_env()
    prefix = unique_prefix()
    out = tmp_path / "received.json"
    procs = Processes(tmp_path, env)
    try:
        sub = procs.start("subscriber", [sys.executable, SUPPORT, "subscribe", prefix, str(out), "120"])
        procs.start("publisher", [sys.executable, SUPPORT, "publish", prefix, "120"])
        assert procs.wait("subscriber", 150) == 0, procs.output("subscriber")[1][-3000:]
        assert sub.returncode == 0
        assert procs.wait("publisher", 30) == 0, procs.output("publisher")[1][-3000:]
    finally:
        procs.kill_all()
    got = json.loads(out.read_text())
    assert set(got) == set(topics(prefix))
    assert all(not v["mismatch"] for v in got.values()), {t: v["mismatch"] for t, v in got.items()}

    pred = got[f"{prefix}/predictions"]["plain"]
    assert got[f"{prefix}/predictions"]["type"] == PREDICTIONS
    assert pred["header"] == {"stamp": {"sec": 12, "nanosec": 300_000_000}, "frame_id": "map"}
    ego, other = pred["pairs"]
    assert (ego["zone_id"], ego["target_id"], ego["interacting_id"], ego["decision"]) == ("ra_entry_3", "12", "ego",
                                                                                          "pass")
    assert ego["p_pass"] == pytest.approx(0.81) and ego["p_yield"] == pytest.approx(0.19)
    assert ego["p_pass_if_ego_yields"] == pytest.approx(0.93)
    assert ego["p_pass_if_ego_continues"] == pytest.approx(0.12)
    assert [m["decision"] for m in ego["modes"]] == ["pass", "yield"]
    assert [m["probability"] for m in ego["modes"]] == pytest.approx([0.81, 0.19])
    for m in ego["modes"]:
        assert m["dt"] == pytest.approx(0.1)
        assert len(m["x"]) == len(m["y"]) == len(m["s"]) == 30
    assert ego["modes"][0]["s"][-1] == pytest.approx(-8.0 + 0.81 * 30)
    assert other["p_pass_if_ego_yields"] == other["p_pass_if_ego_continues"] == other["ttc_target"] == "nan"
    assert other["modes"] == [] and other["zone_id"] == "17"

    objs = got[f"{prefix}/objects"]["plain"]
    assert got[f"{prefix}/objects"]["type"] == OBJECTS
    assert len(objs["objects"]) == 2
    car, truck = objs["objects"]
    assert car["object_id"]["uuid"] == list(range(16)) and truck["object_id"]["uuid"] == list(range(16, 32))
    assert [c["label"] for c in truck["classification"]] == [1, 2]  # CAR, TRUCK
    assert truck["classification"][1]["probability"] == pytest.approx(0.25)
    kin = truck["kinematics"]
    assert kin["pose_with_covariance"]["pose"]["position"]["x"] == pytest.approx(1005.0)
    assert kin["pose_with_covariance"]["covariance"][-1] == pytest.approx(3.5)
    assert kin["twist_with_covariance"]["twist"]["linear"]["x"] == pytest.approx(8.5)
    assert kin["orientation_availability"] == 2 and kin["is_stationary"] is True
    assert truck["shape"]["type"] == 2 and len(truck["shape"]["footprint"]["points"]) == 3
