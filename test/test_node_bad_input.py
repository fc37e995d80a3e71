"""Bad input sent to the node on purpose: rejected, counted in /diagnostics, and the node keeps predicting.

One node process (odometry input, the synthetic roundabout's map) serves the module; an in-process
rclpy probe publishes a valid pair (a target on a merging path, an interacting vehicle on the
circulating path, both at constant speed along the scene's reference paths) with the bad input
mixed in, reads ``/diagnostics``, collects the predictions and calls the parameter service.
Every test streams on fresh object ids and later stamps (except the time-jump test, on purpose).
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from node_support import NODE, Processes, claim_domain, node_argv, run_cli

from cpt_predictor.formats.track_messages import ODOMETRY_TOPIC
from cpt_predictor.scene.scene import Scene

pytestmark = pytest.mark.timeout(120)

ZONE = "rule_50000"
DT_MS = 100
#: Stream length (frames): 10 to fill the 1 s window, then predictions.
FRAMES = 22
#: Wall seconds between two frames (the stamps are the time base; 4x real time).
WALL_DT = 0.025


class Harness:
    """Publishes valid pairs (plus bad input) to the node and reads its answers."""

    def __init__(self, probe, procs, scene: Scene) -> None:
        from nav_msgs.msg import Odometry
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.probe, self.procs, self.zone = probe, procs, scene.zone(ZONE)
        self.pub = probe.node.create_publisher(
            Odometry, ODOMETRY_TOPIC, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        probe.subscribe_predictions()
        self.t_next = 20_000
        self.next_id = 1

    def ids(self) -> tuple[int, int]:
        self.next_id += 2
        return self.next_id - 2, self.next_id - 1

    def message(self, oid: int, role: str, s: float, v: float, t_ms: int):
        """An odometry message of object ``oid`` on the zone's ``role`` path at ``s`` with speed ``v``."""
        from cpt_predictor.ros.messages import odometry_message

        path = self.zone.path(role)
        x, y = path.point_at(s)
        psi = float(path.heading_at(s))
        return odometry_message(oid, t_ms * 1_000_000, float(x), float(y), psi, v * math.cos(psi), v * math.sin(psi))

    def stream(self, extra=None, t0: int | None = None, frames: int = FRAMES):
        """Publish a target (s from -30 m at 5 m/s) and an interacting vehicle (-50 m, 8 m/s) for ``frames``.

        ``extra(k, t_ms, target_msg)`` returns messages to publish after frame k's valid ones (or
        before, when it returns (before, after)).  Returns (target id, interacting id, stamps).
        """
        tid, iid = self.ids()
        t0 = self.t_next if t0 is None else t0
        stamps = [t0 + DT_MS * k for k in range(frames)]
        for k, t in enumerate(stamps):
            sec = k * DT_MS / 1000
            target = self.message(tid, "merging", -30.0 + 5.0 * sec, 5.0, t)
            inter = self.message(iid, "circulating", -50.0 + 8.0 * sec, 8.0, t)
            before, after = [], []
            if extra is not None:
                got = extra(k, t, target)
                before, after = got if isinstance(got, tuple) else ([], got)
            for msg in [*before, target, inter, *after]:
                self.pub.publish(msg)
            self.probe.spin(WALL_DT)
        self.t_next = max(self.t_next, stamps[-1] + 10_000)
        self.wait_for_document(stamps[-1])
        return str(tid), str(iid), stamps

    def wait_for_document(self, stamp_ms: int, timeout: float = 20) -> None:
        self.probe.spin_until(lambda: any(round(d["stamp"] * 1000) == stamp_ms for d in self.probe.docs), timeout,
                              f"the document of stamp {stamp_ms} ms", lambda: self.procs.alive("node"))

    def pair_rows(self, tid: str, iid: str, stamps: list[int]) -> dict[int, dict]:
        """{stamp: row} of the pair (zone ZONE) in the documents of ``stamps``."""
        want = set(stamps)
        rows = {}
        for d in self.probe.docs:
            t = round(d["stamp"] * 1000)
            if t in want:
                for p in d["pairs"]:
                    if (p["zone_id"], str(p["target_id"]), str(p["interacting_id"])) == (ZONE, tid, iid):
                        rows[t] = p
        return rows

    def assert_predicted(self, tid: str, iid: str, stamps: list[int]) -> dict[int, dict]:
        """The pair has a prediction at every stamp with a full 1 s window (the 10th sample on)."""
        rows = self.pair_rows(tid, iid, stamps)
        assert sorted(rows) == stamps[9:], f"pair {tid}/{iid} predicted at {sorted(rows)}, expected {stamps[9:]}"
        for p in rows.values():
            assert 0.0 <= p["p_pass"] <= 1.0
        return rows

    def rejected(self, prefix: str = "rejected.") -> dict[str, int]:
        """The counts of /diagnostics under ``prefix``: ``rejected.`` (bad input) or ``events.`` (time jumps)."""
        d = self.probe.fresh_diagnostics()
        return {k.removeprefix(prefix): int(v) for k, v in d.items() if k.startswith(prefix)}

    def delta(self, before: dict[str, int], prefix: str = "rejected.") -> dict[str, int]:
        after = self.rejected(prefix)
        return {k: after[k] - before.get(k, 0) for k in after if after[k] != before.get(k, 0)}


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad_input")
    probe, env = claim_domain()
    procs = Processes(d, env)
    try:
        run_cli("simulate", "--out", str(d), "--seed", "1", "--duration", "5", env=env)
        scene = Scene.from_map(d / "map.osm")
        # frame_quiet_ms long: frames complete when both objects reported (or a later stamp came), so a
        # test process descheduled between its two messages of a frame cannot make the node cut it short
        procs.start("node", node_argv(d / "map.osm", input_reliability="reliable", diagnostics_period_s=0.2,
                                      frame_quiet_ms=500))
        h = Harness(probe, procs, scene)
        probe.spin_until(lambda: h.pub.get_subscription_count() >= 1 and probe.diag_count > 0, 30,
                         "the node subscribed and publishing diagnostics", lambda: procs.alive("node"))
        probe.spin_until(lambda: probe.diag_int("predictions_subscribers") >= 1, 10, "the probe matched")
        h.dir = d
        tid, iid, stamps = h.stream()  # a clean run first: the pair is predicted
        h.assert_predicted(tid, iid, stamps)
        assert h.rejected() == {}
        yield h
        procs.alive("node")
        assert "internal_error" not in h.rejected()
    finally:
        procs.kill_all()
        probe.close()


def test_nan_and_infinite_poses_are_rejected(harness):
    before = harness.rejected()

    def bad(k, t, target):
        if k % 5:
            return []
        nan_x = harness.message(901, "merging", -20.0, 5.0, t)
        nan_x.pose.pose.position.x = math.nan
        inf_y = harness.message(902, "circulating", -20.0, 5.0, t)
        inf_y.pose.pose.position.y = math.inf
        nan_q = harness.message(903, "circulating", -25.0, 5.0, t)
        nan_q.pose.pose.orientation.w = math.nan
        inf_v = harness.message(904, "circulating", -35.0, 5.0, t)
        inf_v.twist.twist.linear.x = -math.inf
        return [nan_x, inf_y, nan_q, inf_v]

    tid, iid, stamps = harness.stream(bad)
    harness.assert_predicted(tid, iid, stamps)
    n = len(range(0, FRAMES, 5))
    assert harness.delta(before) == {"non_finite_pose": 3 * n, "non_finite_twist": n}


def test_a_nan_copy_of_a_valid_message_does_not_disturb_its_object(harness):
    before = harness.rejected()

    # the target's NaN copy comes before the valid one: the valid one is still accepted
    def copy_first(k, t, target):
        msg = harness.message(int(target.child_frame_id), "merging", 0.0, 5.0, t)
        msg.pose.pose.position.x = math.nan
        return [msg], []

    tid, iid, stamps = harness.stream(copy_first)
    harness.assert_predicted(tid, iid, stamps)
    assert harness.delta(before) == {"non_finite_pose": FRAMES}


def test_duplicate_and_out_of_order_stamps_are_rejected(harness):
    before = harness.rejected()
    sent: dict[int, object] = {}

    def bad(k, t, target):
        sent[k] = target
        if k == 3:
            return [target], []  # twice in a frame still being assembled
        if k == 12:
            return [target]  # again after its frame was processed (complete once both objects reported)
        if k in (6, 15):
            return [sent[k - 2]]  # a stamp 200 ms old: the object has newer samples
        return []

    tid, iid, stamps = harness.stream(bad)
    rows = harness.assert_predicted(tid, iid, stamps)
    assert harness.delta(before) == {"duplicate_stamp": 2, "out_of_order_stamp": 2}
    # the stream's numbers are those of a clean stream (the rejected copies changed nothing)
    tid2, iid2, stamps2 = harness.stream()
    clean = harness.assert_predicted(tid2, iid2, stamps2)
    for (t1, a), (t2, b) in zip(sorted(rows.items()), sorted(clean.items()), strict=True):
        assert a["p_pass"] == pytest.approx(b["p_pass"], abs=1e-12) and t2 - t1 == stamps2[0] - stamps[0]


def test_wrong_frame_id_and_objects_off_the_map_are_rejected(harness):
    before = harness.rejected()

    def bad(k, t, target):
        odom = harness.message(911, "merging", -20.0, 5.0, t)
        odom.header.frame_id = "odom"
        far = harness.message(912, "merging", -20.0, 5.0, t)
        far.pose.pose.position.x += 5000.0
        return [odom, far]

    tid, iid, stamps = harness.stream(bad)
    harness.assert_predicted(tid, iid, stamps)
    assert harness.delta(before) == {"wrong_frame_id": FRAMES, "off_map": FRAMES}


def test_zero_stamps_are_rejected(harness):
    before = harness.rejected()

    def bad(k, t, target):
        return [harness.message(921, "circulating", -30.0, 6.0, 0)] if k % 2 == 0 else []

    tid, iid, stamps = harness.stream(bad)
    harness.assert_predicted(tid, iid, stamps)
    assert harness.delta(before) == {"zero_stamp": len(range(0, FRAMES, 2))}


FOREIGN = r"""
import sys, time
import rclpy
from std_msgs.msg import String
rclpy.init()
try:
    node = rclpy.create_node("foreign_publisher")
    pub = node.create_publisher(String, sys.argv[1], 10)
    print("publishing", flush=True)
    end = time.monotonic() + 30
    while time.monotonic() < end:
        pub.publish(String(data="not an odometry"))
        time.sleep(0.05)
finally:
    rclpy.try_shutdown()
"""


def test_a_wrong_message_type_on_the_input_topic_is_reported(harness):
    before = harness.rejected()
    foreign = subprocess.Popen([sys.executable, "-c", FOREIGN, ODOMETRY_TOPIC], env=harness.procs.env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert foreign.stdout.readline().strip() == "publishing"
        harness.probe.spin_until(lambda: harness.probe.diag_int("rejected.wrong_message_type") > 0, 15,
                                 "the foreign publisher reported in diagnostics")
        tid, iid, stamps = harness.stream()
        harness.assert_predicted(tid, iid, stamps)
        assert harness.delta(before) == {"wrong_message_type": 1}  # reported once per publisher
    finally:
        foreign.kill()
        foreign.wait(5)


def _set_model_file(probe, value: str):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    client = probe.node.create_client(SetParameters, f"{NODE}/set_parameters")
    try:
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(SetParameters.Request(parameters=[Parameter("model_file", value=value)
                                                                    .to_parameter_msg()]))
        probe.spin_until(future.done, 10, "the set_parameters answer")
        return future.result().results[0]
    finally:
        probe.node.destroy_client(client)


def test_a_bad_model_file_set_at_run_time_is_rejected_and_the_old_model_kept(harness):
    tid, iid, stamps = harness.stream()
    reference = harness.assert_predicted(tid, iid, stamps)
    model_before = harness.probe.fresh_diagnostics()["model_file"]
    before = harness.rejected()
    bad = harness.dir / "bad_model.yaml"
    bad.write_text("schema: cpt_predictor/model\nversion: 1\ncpt: {alpha: banana}\n")
    for path in (bad, harness.dir / "missing.yaml"):
        result = _set_model_file(harness.probe, str(path))
        assert not result.successful and str(path) in result.reason
    assert harness.delta(before) == {"bad_model_file": 2}
    assert harness.probe.fresh_diagnostics()["model_file"] == model_before
    tid2, iid2, stamps2 = harness.stream()
    again = harness.assert_predicted(tid2, iid2, stamps2)
    np.testing.assert_allclose([p["p_pass"] for _, p in sorted(again.items())],
                               [p["p_pass"] for _, p in sorted(reference.items())], atol=1e-12)
    # a good file is taken
    result = _set_model_file(harness.probe, model_before)
    assert result.successful, result.reason


def test_time_jumping_backwards_clears_the_history(harness):
    tid, iid, stamps = harness.stream()
    harness.assert_predicted(tid, iid, stamps)
    d0 = harness.probe.fresh_diagnostics()
    before, events_before = harness.rejected(), harness.rejected("events.")
    t_back = stamps[-1] - 8_000  # a looped bag: 8 s back
    tid2, iid2, stamps2 = harness.stream(t0=t_back)
    harness.assert_predicted(tid2, iid2, stamps2)  # a fresh 1 s window, then predictions again
    d1 = harness.probe.fresh_diagnostics()
    assert int(d1["history_resets"]) == int(d0["history_resets"]) + 1
    assert harness.delta(events_before, "events.") == {"time_jumped_back": 1}
    assert harness.delta(before) == {}  # an event, not bad input: and no sample was taken for out of order
    assert int(d1["tracked_objects"]) == 2  # the objects of before the jump are gone


def test_an_object_lagging_the_others_is_late_not_a_time_jump(harness):
    """A per-object stream drained late (its stamps in order, 1.5 s behind the rest) clears nothing."""
    (lagging, _) = harness.ids()
    d0 = harness.probe.fresh_diagnostics()
    before = harness.rejected("events.")

    def extra(k: int, t: int, _target):
        # frames 0-9 on time, then silent, then frames 10-24 arriving 1.5 s late (own order kept)
        if k < 10 or k >= 25:
            stamp = t if k < 10 else t - 1500
            return [harness.message(lagging, "merging", -45.0, 0.0, stamp)]
        return []

    tid, iid, stamps = harness.stream(extra, frames=40)
    harness.assert_predicted(tid, iid, stamps)  # a reset would cost the pair a 1 s window of predictions
    d1 = harness.probe.fresh_diagnostics()
    assert int(d1["history_resets"]) == int(d0["history_resets"])
    assert "time_jumped_back" not in harness.delta(before, "events.")


def test_the_node_survives_a_burst_of_everything(harness):
    """Several kinds in one frame, the valid pair's own frame among them."""
    before = harness.rejected()

    def bad(k, t, target):
        if k != 4:
            return []
        a = harness.message(931, "merging", -20.0, 5.0, t)
        a.pose.pose.position.x = math.nan
        b = harness.message(932, "merging", -20.0, 5.0, t)
        b.header.frame_id = ""
        c = harness.message(933, "merging", -20.0, 5.0, 0)
        e = harness.message(934, "merging", -20.0, 5.0, t)
        e.child_frame_id = ""
        return [a, b, c, e, target]

    tid, iid, stamps = harness.stream(bad)
    harness.assert_predicted(tid, iid, stamps)
    assert harness.delta(before) == {"non_finite_pose": 1, "wrong_frame_id": 1, "zero_stamp": 1,
                                     "missing_object_id": 1, "duplicate_stamp": 1}


def test_pose_style_a_topic_of_the_wrong_type_is_reported_and_the_others_predicted(tmp_path, harness):
    """Per-object topics: one matching the pattern but carrying std_msgs/String is counted, the real ones used."""
    from geometry_msgs.msg import PoseStamped
    from message_support import pose_message
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from cpt_predictor.formats.track_messages import pose_topic

    probe, env = claim_domain()  # a node of its own (same name as the module's): a domain of its own
    procs = Processes(tmp_path, env)
    try:
        procs.start("node", node_argv(harness.dir / "map.osm", input_style="pose", input_reliability="reliable",
                                      diagnostics_period_s=0.2, topic_discovery_period_s=0.2, frame_quiet_ms=500))
        probe.subscribe_predictions()
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        pubs = {oid: probe.node.create_publisher(PoseStamped, pose_topic(oid), qos) for oid in (1, 2)}
        wrong = probe.node.create_publisher(String, pose_topic(99), qos)
        probe.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 30,
                         "the node subscribed to both pose topics", lambda: procs.alive("node"))
        # wait for the node's predictions publisher to match this probe (as the module fixture does):
        # without it, on a loaded machine the frames were processed before the match and only the last
        # frame's document arrived (issue 13: [32100] instead of 30900..32100)
        probe.spin_until(lambda: probe.diag_count > 0 and probe.diag_int("predictions_subscribers") >= 1, 30,
                         "the node publishing diagnostics and its predictions matched to the probe",
                         lambda: procs.alive("node"))
        wrong.publish(String(data="not a pose"))
        stamps = [30_000 + DT_MS * k for k in range(FRAMES)]
        for k, t in enumerate(stamps):
            for oid, role, s0, v in ((1, "merging", -30.0, 5.0), (2, "circulating", -50.0, 8.0)):
                path, s = harness.zone.path(role), s0 + v * k * DT_MS / 1000
                (x, y), psi = path.point_at(s), float(path.heading_at(s))
                pubs[oid].publish(pose_message(t * 1_000_000, float(x), float(y), psi))
            probe.spin(WALL_DT)
        probe.spin_until(lambda: any(round(d["stamp"] * 1000) == stamps[-1] for d in probe.docs), 20,
                         "the last frame's document", lambda: procs.alive("node"))
        pair = (ZONE, 1, 2)
        predicted = sorted(round(d["stamp"] * 1000) for d in probe.docs
                           if any((p["zone_id"], p["target_id"], p["interacting_id"]) == pair for p in d["pairs"]))
        assert predicted == stamps[9:]
        probe.spin_until(lambda: probe.diag_int("rejected.wrong_message_type") == 1, 10, "the wrong topic reported")
        assert int(probe.fresh_diagnostics()["input_topics"]) == 2
    finally:
        procs.kill_all()
        probe.close()


def _set_atomically(probe, **values):
    from rcl_interfaces.srv import SetParametersAtomically
    from rclpy.parameter import Parameter

    client = probe.node.create_client(SetParametersAtomically, f"{NODE}/set_parameters_atomically")
    try:
        assert client.wait_for_service(timeout_sec=10)
        request = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        future = client.call_async(request)
        probe.spin_until(future.done, 10, "the set_parameters_atomically answer")
        return future.result().result
    finally:
        probe.node.destroy_client(client)


def test_one_request_with_a_good_model_and_a_bad_range_changes_nothing(harness):
    """The on-set callback only validates: a request that fails must not have swapped the model."""
    from ros_tools_support import ROOT

    model_before = harness.probe.fresh_diagnostics()["model_file"]
    paper = str(ROOT / "config" / "cpt_params_paper.yaml")
    result = _set_atomically(harness.probe, model_file=paper, max_target_dist_m=-5.0)
    assert not result.successful
    assert harness.probe.fresh_diagnostics()["model_file"] == model_before
    result = _set_atomically(harness.probe, model_file=paper, max_target_dist_m=35.0)
    assert result.successful, result.reason
    assert harness.probe.fresh_diagnostics()["model_file"] == paper
    result = _set_atomically(harness.probe, model_file=model_before, max_target_dist_m=40.0)
    assert result.successful, result.reason
    assert harness.probe.fresh_diagnostics()["model_file"] == model_before
