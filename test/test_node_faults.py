"""Faults around the node: start-up failures, a burst of 10,000 messages, objects that vanish and
reappear, stamps jumping forward, the node killed and restarted in the middle of a stream.

Start-up failures need no ROS traffic: the node must exit non-zero within seconds with one error
line naming the file.  The run-time tests share one node process (odometry input, the simulator's
roundabout map) and an in-process probe, reusing the harness of ``test_node_bad_input``.
"""

from __future__ import annotations

import math
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from node_support import Processes, claim_domain, domain_env, node_argv, run_cli
from ros_tools_support import ROOT
from test_node_bad_input import DT_MS, WALL_DT, ZONE, Harness, _set_model_file

from cpt_predictor.scene.scene import Scene

pytestmark = pytest.mark.timeout(180)  # generous: a node start on a loaded machine is slow

#: Node parameters of the run-time tests (see test_node_bad_input for frame_quiet_ms).
NODE_PARAMS = dict(input_reliability="reliable", diagnostics_period_s=0.2, frame_quiet_ms=500)


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("faults")
    _, env = domain_env()
    run_cli("simulate", "--out", str(d), "--seed", "1", "--duration", "5", env=env)
    return d


# -- start-up failures ----------------------------------------------------------------------


def _bad_start(sim: Path, case: str) -> tuple[dict[str, str], Path]:
    """Node parameters of a start-up failure ``case`` and the file the error must name."""
    good_map = sim / "map.osm"
    if case == "missing_map":
        return {"map_file": sim / "no_such_map.osm"}, sim / "no_such_map.osm"
    if case == "corrupt_map":
        bad = sim / "garbage.osm"
        bad.write_bytes(b"\x00\x01 this is not <osm> xml at all\n" * 20)
        return {"map_file": bad}, bad
    if case == "missing_model":
        return {"map_file": good_map, "model_file": sim / "no_such_model.yaml"}, sim / "no_such_model.yaml"
    if case == "corrupt_model":
        bad = sim / "corrupt_model.yaml"
        bad.write_text("schema: cpt_predictor/params\nversion: 1\ncpt: [unclosed\n  : :\n")
        return {"map_file": good_map, "model_file": bad}, bad
    if case == "out_of_range_model":
        text = (ROOT / "config" / "cpt_params.yaml").read_text()
        bad = sim / "out_of_range_model.yaml"
        bad.write_text(re.sub(r"(?m)^  alpha: .*$", "  alpha: 5.0", text, count=1))
        assert "alpha: 5.0" in bad.read_text()
        return {"map_file": good_map, "model_file": bad}, bad
    raise AssertionError(case)


@pytest.mark.parametrize("case", ["missing_map", "corrupt_map", "missing_model", "corrupt_model",
                                  "out_of_range_model"])
def test_a_bad_file_at_start_stops_the_node_with_one_error_line(sim_dir, tmp_path, case):
    params, named = _bad_start(sim_dir, case)
    _, env = domain_env()
    procs = Processes(tmp_path, env)
    try:
        map_file = params.pop("map_file")
        t0 = time.monotonic()
        procs.start("node", node_argv(map_file, **params))
        rc = procs.wait("node", 60)  # it fails fast; the bound is for a loaded machine
        took = time.monotonic() - t0
        out, err = procs.output("node")
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert rc != 0, f"the node exited 0 on {case}: {err}"
        assert "Traceback" not in err + out
        assert len(lines) == 1, f"expected one error line, got:\n{err}"
        assert lines[0].startswith("cpt_predictor_node: error:") and str(named) in lines[0], lines[0]
        assert took < 60
        if case == "out_of_range_model":
            assert "alpha" in lines[0] and "range" in lines[0], lines[0]
    finally:
        procs.kill_all()


# -- run time: one node for the module ---------------------------------------------------------

ZONE_B = "rule_50002"  # the roundabout's opposite entry: a second pair that does not interact with ZONE's


def _rss_mb(pid: int) -> float:
    """Resident size (MB) of process ``pid`` from /proc/<pid>/status."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS in /proc/{pid}/status")


def _wait_ready(h: Harness, timeout: float = 40) -> None:
    """Until the (re)started node publishes diagnostics and sees the probe's predictions subscription."""
    h.probe.diag, h.probe.diag_count = {}, 0
    h.probe.spin_until(lambda: h.pub.get_subscription_count() >= 1 and h.probe.diag_count > 0, timeout,
                       "the node subscribed and publishing diagnostics", lambda: h.procs.alive("node"))
    h.probe.spin_until(lambda: h.probe.diag_int("predictions_subscribers") >= 1, 10, "the probe matched")


@pytest.fixture(scope="module")
def faults(sim_dir, tmp_path_factory):
    probe, env = claim_domain()
    procs = Processes(tmp_path_factory.mktemp("faults_node"), env)
    try:
        scene = Scene.from_map(sim_dir / "map.osm")
        procs.start("node", node_argv(sim_dir / "map.osm", **NODE_PARAMS))
        h = Harness(probe, procs, scene)
        h.scene, h.dir = scene, sim_dir
        _wait_ready(h)
        yield h
        procs.alive("node")
    finally:
        procs.kill_all()
        probe.close()


def _on_path(h: Harness, zone_id: str, oid: int, role: str, s: float, v: float, t_ms: int):
    from cpt_predictor.ros.messages import odometry_message

    path = h.scene.zone(zone_id).path(role)
    x, y = path.point_at(s)
    psi = float(path.heading_at(s))
    return odometry_message(oid, t_ms * 1_000_000, float(x), float(y), psi, v * math.cos(psi), v * math.sin(psi))


def _publish_pairs(h: Harness, stamps: list[int], pairs: dict[tuple[str, int, int], list[bool]],
                   wall_dt: float = WALL_DT) -> None:
    """Each pair (zone, target id, interacting id) at frame k when its mask says so; then the last document."""
    for k, t in enumerate(stamps):
        sec = k * DT_MS / 1000
        for (zone_id, tid, iid), mask in pairs.items():
            if mask[k]:
                h.pub.publish(_on_path(h, zone_id, tid, "merging", -30.0 + 5.0 * sec, 5.0, t))
                h.pub.publish(_on_path(h, zone_id, iid, "circulating", -50.0 + 8.0 * sec, 8.0, t))
        h.probe.spin(wall_dt)
    h.t_next = max(h.t_next, stamps[-1] + 10_000)
    h.wait_for_document(stamps[-1])


def _predicted_at(h: Harness, zone_id: str, tid: int, iid: int) -> list[int]:
    key = (zone_id, tid, iid)
    return sorted({round(d["stamp"] * 1000) for d in h.probe.docs
                   if any((p["zone_id"], p["target_id"], p["interacting_id"]) == key for p in d["pairs"])})


def test_a_burst_of_10000_messages_leaves_the_node_running_and_bounded(faults):
    from cpt_predictor.ros.messages import odometry_message

    h = faults
    pid = h.procs.procs["node"].pid
    tid, iid, stamps = h.stream()
    h.assert_predicted(tid, iid, stamps)
    before = h.rejected()
    frames0 = int(h.probe.fresh_diagnostics()["frames_processed"])
    rss0 = _rss_mb(pid)
    # 100 frames of 100 objects on the roundabout's island (valid, on no path), published without pause
    t0, n_frames, n_objects = h.t_next, 100, 100
    rng = np.random.default_rng(0)
    start = time.monotonic()
    for k in range(n_frames):
        t_ns = (t0 + DT_MS * k) * 1_000_000
        for j in range(n_objects):
            x, y = rng.uniform(-4.0, 4.0, 2)
            h.pub.publish(odometry_message(5000 + j, t_ns, float(x), float(y), 0.0, 1.0, 0.0))
    published_s = time.monotonic() - start
    h.t_next = t0 + DT_MS * n_frames + 10_000
    rss = [rss0]

    def caught_up() -> bool:
        rss.append(_rss_mb(pid))
        return any(round(d["stamp"] * 1000) == t0 + DT_MS * (n_frames - 1) for d in h.probe.docs)

    h.probe.spin_until(caught_up, 45, "the burst's last frame processed", lambda: h.procs.alive("node"))
    burst_frames = int(h.probe.fresh_diagnostics()["frames_processed"]) - frames0
    seen = h.probe.diag_max.get("tracked_objects", 0)
    # afterwards a valid pair is predicted as before
    tid, iid, stamps = h.stream()
    h.assert_predicted(tid, iid, stamps)
    rss.append(_rss_mb(pid))
    print(f"burst: {n_frames * n_objects} messages published in {published_s:.2f} s; "
          f"{burst_frames} frames processed, up to {seen:.0f} objects tracked; "
          f"RSS {rss0:.0f} MB -> max {max(rss):.0f} MB, end {rss[-1]:.0f} MB")
    assert burst_frames >= n_frames // 2  # the burst was taken, not dropped wholesale
    assert max(rss) < 400 and max(rss) - rss0 < 100, (rss0, max(rss))
    assert "internal_error" not in h.delta(before)


def test_objects_that_vanish_are_forgotten_and_reacquired_with_a_fresh_window(faults):
    """Pair B is silent for 1.2 s (> stale_timeout_s 1 s) while pair A goes on: A loses nothing."""
    h = faults
    before = h.rejected()
    n = 42
    stamps = [h.t_next + DT_MS * k for k in range(n)]
    a, b = (ZONE, 61, 62), (ZONE_B, 63, 64)
    gone = range(15, 27)
    _publish_pairs(h, stamps, {a: [True] * n, b: [k not in gone for k in range(n)]})
    assert _predicted_at(h, *a) == stamps[9:]
    # B: up to its disappearance, then again only once a full window (10 samples) has refilled
    assert _predicted_at(h, *b) == stamps[9:15] + stamps[27 + 9:]
    d = h.delta(before)
    assert "internal_error" not in d, d


def test_stamps_jumping_forward_10_s_restart_the_windows(faults):
    h = faults
    before, events_before = h.rejected(), h.rejected("events.")
    resets = int(h.probe.fresh_diagnostics()["history_resets"])
    first = [h.t_next + DT_MS * k for k in range(15)]
    second = [first[-1] + 10_000 + DT_MS * k for k in range(20)]
    stamps = first + second
    pair = (ZONE, 71, 72)
    # the pair's motion continues across the jump as if nothing happened (the positions of frame k)
    _publish_pairs(h, stamps, {pair: [True] * len(stamps)})
    assert _predicted_at(h, *pair) == first[9:] + second[9:]
    d1 = h.probe.fresh_diagnostics()
    assert int(d1["history_resets"]) == resets  # forward is not a loop: no reset, the old samples age out
    d, events = h.delta(before), h.delta(events_before, "events.")
    assert "internal_error" not in d and "time_jumped_back" not in events, (d, events)
    assert events.get("time_jumped_forward", 0) >= 1, events  # the move is counted, as an event


def test_the_node_killed_mid_stream_and_restarted_predicts_again(faults):
    """SIGKILL in the middle of a 10 Hz stream, a new node started; the stream never pauses."""
    h = faults
    h.stream()
    pair = (ZONE, 81, 82)
    t0 = h.t_next
    stamps: list[int] = []

    def frame(k: int) -> None:
        t = t0 + DT_MS * k
        sec = k * DT_MS / 1000
        h.pub.publish(_on_path(h, ZONE, 81, "merging", -32.0 + 2.0 * sec, 2.0, t))
        h.pub.publish(_on_path(h, ZONE, 82, "circulating", -55.0 + 4.0 * sec, 4.0, t))
        stamps.append(t)
        h.probe.spin(0.1)

    for k in range(15):
        frame(k)
    h.wait_for_document(stamps[-1])
    assert _predicted_at(h, *pair) == stamps[9:]
    killed_at = stamps[-1]
    proc = h.procs.procs["node"]
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    h.procs.start("node", node_argv(h.dir / "map.osm", **NODE_PARAMS))
    h.probe.diag, h.probe.diag_count = {}, 0
    k = 15
    deadline = time.monotonic() + 40
    while not (h.probe.diag_count > 0 and h.probe.diag_int("predictions_subscribers") >= 1):
        assert time.monotonic() < deadline, "the restarted node did not come up within 40 s"
        h.procs.alive("node")
        frame(k)
        k += 1
    for _ in range(20):
        frame(k)
        k += 1
    h.t_next = stamps[-1] + 10_000
    h.wait_for_document(stamps[-1])
    after = [round(d["stamp"] * 1000) for d in h.probe.docs if round(d["stamp"] * 1000) > killed_at]
    first = min(after)  # the first frame the restarted node took
    got = [t for t in _predicted_at(h, *pair) if t > killed_at]
    want_from = stamps.index(first) + 10  # a full window (plus one frame: the first may have held one object)
    assert set(stamps[want_from:]) <= set(got), (first, got)
    assert min(got) >= first + 9 * DT_MS  # a fresh window: nothing from before the kill


def test_an_out_of_range_model_set_at_run_time_is_rejected_and_the_old_model_kept(faults):
    h = faults
    tid, iid, stamps = h.stream()
    reference = h.assert_predicted(tid, iid, stamps)
    model_before = h.probe.fresh_diagnostics()["model_file"]
    before = h.rejected()
    bad = h.dir / "reload_out_of_range.yaml"
    text = (ROOT / "config" / "cpt_params.yaml").read_text()
    bad.write_text(re.sub(r"(?m)^  temperature: .*$", "  temperature: -1.0", text, count=1))
    result = _set_model_file(h.probe, str(bad))
    assert not result.successful and str(bad) in result.reason and "temperature" in result.reason, result.reason
    assert h.delta(before) == {"bad_model_file": 1}
    assert h.probe.fresh_diagnostics()["model_file"] == model_before
    tid2, iid2, stamps2 = h.stream()
    again = h.assert_predicted(tid2, iid2, stamps2)
    np.testing.assert_allclose([p["p_pass"] for _, p in sorted(again.items())],
                               [p["p_pass"] for _, p in sorted(reference.items())], atol=1e-12)


def test_bytes_that_do_not_deserialize_are_rejected_and_the_pair_predicted(faults):
    """Raw CDR garbage on the odometry topic (a publisher of the right type sending broken bytes)."""
    h = faults
    before = h.rejected()
    from rclpy.serialization import serialize_message

    valid = serialize_message(h.message(999, "merging", -20.0, 5.0, h.t_next))
    # a CDR header and noise, a header alone, a valid message cut short (an empty sample is not sent:
    # Fast DDS then stalls the probe's own writer)
    garbage = [b"\x00\x01\x00\x00" + b"\xff" * 37, b"\x00\x01\x00\x00", valid[: len(valid) // 2]]

    def bad(k, t, target):
        return garbage if k == 5 else []

    tid, iid, stamps = h.stream(bad)
    h.assert_predicted(tid, iid, stamps)
    d = h.delta(before)
    assert d == {"malformed_message": len(garbage)}, d
