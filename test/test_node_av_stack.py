"""Inside an AV stack: Autoware's TrackedObjects in, the typed PairPredictionArray out, the ego vehicle in the pairs.

Real rclpy processes: the node in one, an in-process probe that publishes a synthetic roundabout
(``simulate``) frame by frame, collects the JSON documents and the typed messages, and reads
/diagnostics.  The numbers must be those of ``cpt-predictor predict`` on the same track file:

* ``input_style: autoware``: one TrackedObjects per frame (UUIDs, a pedestrian that is skipped);
* an ego vehicle on its own odometry topic (one track of the scenario, as the AV): its pairs are the
  offline ones with the ego's id, carry the conditional probabilities (in the document and in the
  typed message), and a stale or malformed ego message is rejected and counted while the rest goes on.
"""

from __future__ import annotations

import csv
import math
from collections import Counter

import numpy as np
import pytest
from node_support import Processes, claim_domain, domain_env, node_argv, run_cli

pytest.importorskip("autoware_perception_msgs.msg", reason="the interface packages are not built or not sourced "
                    "(scripts/bootstrap.sh, scripts/ros_env.sh)")
pytest.importorskip("cpt_predictor_msgs.msg")

from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.formats.prediction_document import FLOAT_FIELDS
from cpt_predictor.formats.track_messages import ODOMETRY_TOPIC

pytestmark = pytest.mark.timeout(180)

SEED, DURATION_S = 7, 40  # ~180 pair-frames on the reference machine; only a lower bound is asserted
WALL_DT = 0.025  # 4x real time
TOL = 1e-7  # as test_node_equivalence (messages round the states in the last bits)
EGO_TOPIC = "/ego/odometry"


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    d = tmp_path_factory.mktemp("av_stack")
    _, env = domain_env()
    run_cli("simulate", "--out", str(d), "--seed", str(SEED), "--duration", str(DURATION_S), env=env)
    tracks_csv = d / "vehicle_tracks_000.csv"
    run_cli("predict", "--map", str(d / "map.osm"), "--tracks", str(tracks_csv), "--out", str(d / "predict.csv"),
            env=env)
    with open(d / "predict.csv") as f:
        offline = {(int(r["timestamp_ms"]), r["target_id"], r["interacting_id"]): {c: float(r[c]) for c in FLOAT_FIELDS}
                   for r in csv.DictReader(f)}
    assert len(offline) > 30, "the scenario must have pairs to compare"
    return {"dir": d, "tracks": read_tracks(tracks_csv), "offline": offline}


def _uuid(track_id: int) -> str:
    return int(track_id).to_bytes(16, "big").hex()


def _frames(tracks):
    """[(t_ms, rows of that frame)] of the track table."""
    order = np.lexsort((tracks.track_id, tracks.timestamp_ms))
    t = tracks.timestamp_ms[order]
    out = []
    for stamp in np.unique(t):
        idx = order[t == stamp]
        out.append((int(stamp), idx))
    return out


class Run:
    """The node with ``params``, a probe collecting documents and typed messages."""

    def __init__(self, tmp_path, scenario, **params) -> None:
        from cpt_predictor_msgs.msg import PairPredictionArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.probe, env = claim_domain()
        self.procs = Processes(tmp_path, env)
        self.procs.start("node", node_argv(scenario["dir"] / "map.osm", input_reliability="reliable",
                                           frame_quiet_ms=300, diagnostics_period_s=0.2, **params))
        self.probe.subscribe_predictions()
        self.typed: list = []
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.probe.node.create_subscription(PairPredictionArray, "/cpt_predictor/pair_predictions",
                                            self.typed.append, qos)
        from autoware_perception_msgs.msg import PredictedObjects
        from visualization_msgs.msg import MarkerArray

        self.objects: list = []
        self.markers: list = []
        self.probe.node.create_subscription(PredictedObjects, "/cpt_predictor/predicted_objects",
                                            self.objects.append, qos)
        self.probe.node.create_subscription(MarkerArray, "/cpt_predictor/markers", self.markers.append, qos)
        self.qos = qos

    def wait_up(self, pubs) -> None:
        self.probe.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs)
                              and self.probe.diag_int("predictions_subscribers") >= 1, 30,
                              "the node subscribed and matched", lambda: self.procs.alive("node"))

    def wait_for(self, stamp_ms: int) -> None:
        self.probe.spin_until(lambda: any(round(d["stamp"] * 1000) == stamp_ms for d in self.probe.docs)
                              and any(m.header.stamp.sec * 1000 + m.header.stamp.nanosec // 10**6 == stamp_ms
                                      for m in self.typed), 30, f"the document and typed message of {stamp_ms} ms",
                              lambda: self.procs.alive("node"))

    def close(self) -> None:
        self.procs.kill_all()
        self.probe.close()

    def pairs(self) -> dict[tuple[int, str, str], dict]:
        out = {}
        for d in self.probe.docs:
            for p in d["pairs"]:
                out[(p["timestamp_ms"], str(p["target_id"]), str(p["interacting_id"]))] = p
        return out

    def typed_pairs(self) -> dict[tuple[int, str, str], object]:
        return {(p.timestamp_ms, p.target_id, p.interacting_id): p for m in self.typed for p in m.pairs}


def _assert_close(got: dict, want: dict, key) -> None:
    for f in FLOAT_FIELDS:
        a, b = want[f], got[f]
        if b is None or (isinstance(b, float) and math.isnan(b)):
            assert not np.isfinite(a), (key, f, a)
        else:
            assert abs(a - b) <= TOL * max(1.0, abs(a)), f"{f} of {key}: offline {a!r}, online {b!r}"


def test_autoware_tracked_objects_in_give_the_predictions_of_predict_and_the_typed_message_equals_the_document(
        tmp_path, scenario):
    from autoware_perception_msgs.msg import ObjectClassification, TrackedObject, TrackedObjects

    from cpt_predictor.ros.messages import tracked_objects_messages

    run = Run(tmp_path, scenario, input_style="autoware")
    try:
        pub = run.probe.node.create_publisher(TrackedObjects, "/perception/object_recognition/tracking/objects",
                                              run.qos)
        run.wait_up([pub])
        tr = scenario["tracks"]
        frames = _frames(tr)
        order = np.concatenate([idx for _, idx in frames])
        messages = tracked_objects_messages(tr.track_id[order], tr.timestamp_ms[order].astype(np.int64) * 1_000_000,
                                            tr.x[order], tr.y[order], tr.psi_rad[order], tr.vx[order], tr.vy[order])
        for (_, idx), (_, msg) in zip(frames, messages, strict=True):
            walker = TrackedObject()  # a pedestrian on the map: skipped, never an object
            walker.object_id.uuid = list(range(16))
            walker.classification = [ObjectClassification(label=ObjectClassification.PEDESTRIAN, probability=0.9)]
            walker.kinematics.pose_with_covariance.pose.position.x = float(tr.x[idx[0]])
            walker.kinematics.pose_with_covariance.pose.position.y = float(tr.y[idx[0]])
            walker.kinematics.pose_with_covariance.pose.orientation.w = 1.0
            walker.kinematics.orientation_availability = walker.kinematics.AVAILABLE
            walker.shape.dimensions.x, walker.shape.dimensions.y, walker.shape.dimensions.z = 0.5, 0.5, 1.7
            msg.objects.append(walker)
            pub.publish(msg)
            run.probe.spin(WALL_DT)
        run.wait_for(frames[-1][0])
        diag = run.probe.fresh_diagnostics(15)
    finally:
        run.close()
    by_uuid = {_uuid(i): str(i) for i in set(scenario["tracks"].track_id.tolist())}
    online = {(t, by_uuid[a], by_uuid[b]): p for (t, a, b), p in run.pairs().items()}
    assert set(online) == set(scenario["offline"])
    for key, want in scenario["offline"].items():
        _assert_close(online[key], want, key)
    typed = run.typed_pairs()
    assert len(typed) == len(online)
    for (t, a, b), p in run.pairs().items():
        m = typed[(t, a, b)]
        assert (m.zone_id, m.decision) == (str(p["zone_id"]), p["decision"])
        for f in FLOAT_FIELDS:
            v = getattr(m, f)
            assert (p[f] is None and not math.isfinite(v)) or v == pytest.approx(p[f], abs=1e-12)
        assert math.isnan(m.p_pass_if_ego_yields) and math.isnan(m.p_pass_if_ego_continues)  # no ego here
    # the two modes: in the document, the typed message, PredictedObjects and the markers
    with_pairs = [d for d in run.probe.docs if d["pairs"]]
    for d in with_pairs:
        for p in d["pairs"]:
            modes = {m["decision"]: m for m in p["modes"]}
            assert set(modes) == {"pass", "yield"}, p
            assert modes["pass"]["probability"] == pytest.approx(p["p_pass"], abs=1e-12)
            assert modes["yield"]["probability"] == pytest.approx(p["p_yield"], abs=1e-12)
            # the default mode output: Autoware's 15 s at 0.5 s
            assert all(len(m["x"]) == len(m["y"]) == len(m["s"]) == 30 and m["dt"] == pytest.approx(0.5)
                       for m in modes.values())
            assert all(b >= a - 1e-2 for m in modes.values() for a, b in zip(m["s"], m["s"][1:], strict=False))
            # (forwards: the optimum never reverses by more than a centimetre)
            tm = typed[(p["timestamp_ms"], str(p["target_id"]), str(p["interacting_id"]))]
            assert [(m.decision, len(m.x)) for m in tm.modes] == [("pass", 30), ("yield", 30)]
            np.testing.assert_allclose(tm.modes[0].x, modes["pass"]["x"], atol=1e-9)
    # PredictedObjects: every object of every frame (the pedestrian too), its class and shape as it came;
    # the targets with their two modes (confidences P(pass), P(yield)), the others one path of confidence 1
    by_stamp = {m.header.stamp.sec * 1000 + m.header.stamp.nanosec // 10**6: m for m in run.objects}
    docs = {round(d["stamp"] * 1000): d for d in run.probe.docs}
    assert set(by_stamp) == {t for t, _ in frames}
    for t, idx in frames:
        objs = by_stamp[t].objects
        want = {_uuid(i) for i in tr.track_id[idx].tolist()} | {bytes(range(16)).hex()}
        assert {bytes(o.object_id.uuid).hex() for o in objs} == want
        p_pass = {}
        for p in docs[t]["pairs"]:  # a target in several pairs: the first-arriving interacting vehicle's
            ttc = math.inf if p["ttc_interacting"] is None else p["ttc_interacting"]
            if p["target_id"] not in p_pass or ttc < p_pass[p["target_id"]][1]:
                p_pass[p["target_id"]] = (p["p_pass"], ttc)
        for o in objs:
            paths = o.kinematics.predicted_paths
            # the default mode output, Autoware's 15 s at 0.5 s, for the targets' modes and everyone else's path
            assert all(len(pp.path) == 30 and (pp.time_step.sec, pp.time_step.nanosec) == (0, 500_000_000)
                       for pp in paths)
            uid = bytes(o.object_id.uuid).hex()
            if uid in p_pass:
                assert [pp.confidence for pp in paths] == pytest.approx([p_pass[uid][0], 1 - p_pass[uid][0]], abs=1e-6)
            else:
                assert [pp.confidence for pp in paths] == [1.0]
            if uid == bytes(range(16)).hex():
                assert [c.label for c in o.classification] == [ObjectClassification.PEDESTRIAN]
                assert o.shape.dimensions.z == pytest.approx(1.7)
            else:
                assert [c.label for c in o.classification] == [ObjectClassification.CAR]
    strips = [m for arr in run.markers for m in arr.markers if m.ns == "modes"]
    assert strips and all(m.type == m.LINE_STRIP and len(m.points) == 30 for m in strips)
    assert int(diag["skipped.not_a_vehicle"]) == len(frames)
    assert diag["typed_output"] == "on" and not [k for k in diag if k.startswith("rejected.")], diag


def _ego_run(tmp_path, scenario, ego_track: str, bad_ego: bool):
    """The scenario with ``ego_track`` as the AV on its own odometry topic; (pairs, typed pairs, diagnostics)."""
    from nav_msgs.msg import Odometry

    from cpt_predictor.ros.messages import odometry_messages

    run = Run(tmp_path, scenario, input_style="odometry", use_ego_odometry=True, ego_id="ego",
              remaps={"~/input/ego_odometry": EGO_TOPIC})
    try:
        pub = run.probe.node.create_publisher(Odometry, ODOMETRY_TOPIC, run.qos)
        ego_pub = run.probe.node.create_publisher(Odometry, EGO_TOPIC, run.qos)
        run.wait_up([pub, ego_pub])
        tr = scenario["tracks"]
        frames = _frames(tr)
        for n, (_, idx) in enumerate(frames):
            msgs = list(odometry_messages(tr.track_id[idx], (tr.timestamp_ms[idx] * 1_000_000).astype(np.int64),
                                          tr.x[idx], tr.y[idx], tr.psi_rad[idx], tr.vx[idx], tr.vy[idx]))
            for m in msgs:
                if m.child_frame_id == ego_track:
                    m.child_frame_id = "base_link"  # Autoware's kinematic_state: the body frame, not an id
                    ego_pub.publish(m)
                    if bad_ego and n == len(frames) // 2:  # a malformed and a stale ego message mid-stream
                        bad = Odometry()
                        bad.header = m.header
                        bad.pose.pose.position.x = math.nan
                        ego_pub.publish(bad)
                        old = Odometry()
                        old.header.frame_id = "map"
                        old.header.stamp.sec = max(1, m.header.stamp.sec - 20)
                        old.pose = m.pose
                        ego_pub.publish(old)
                else:
                    pub.publish(m)
            run.probe.spin(WALL_DT)
        run.wait_for(frames[-1][0])
        diag = run.probe.fresh_diagnostics(15)
    finally:
        run.close()
    texts = [m.text for arr in run.markers for m in arr.markers if m.ns == "p_pass"]
    return run.pairs(), run.typed_pairs(), {**diag, "marker_texts": texts}


def test_the_ego_on_the_ring_pairs_like_a_track_carries_the_conditionals_and_bad_ego_input_is_counted(
        tmp_path, scenario):
    offline = scenario["offline"]
    targets = {k[1] for k in offline}
    # the AV: the busiest interacting vehicle that is never a target
    ego_track = next(i for i, _ in Counter(k[2] for k in offline).most_common() if i not in targets)
    online, typed, diag = _ego_run(tmp_path, scenario, ego_track, bad_ego=True)
    want = {(t, a, "ego" if b == ego_track else b): v for (t, a, b), v in offline.items()}
    assert set(online) == set(want)
    for key, w in want.items():
        _assert_close(online[key], w, key)
    ego_pairs = [k for k in online if k[2] == "ego"]
    assert len(ego_pairs) >= 5
    for k in online:
        p, m = online[k], typed[k]
        if k[2] == "ego":
            for f in ("p_pass_if_ego_yields", "p_pass_if_ego_continues"):
                assert 0.0 <= p[f] <= 1.0 and getattr(m, f) == pytest.approx(p[f], abs=1e-12)
        else:
            assert "p_pass_if_ego_yields" not in p and math.isnan(m.p_pass_if_ego_yields)
    assert any(" vs ego: " in t and "ego yields:" in t for t in diag.pop("marker_texts"))  # the markers too
    assert int(diag["rejected.ego_non_finite_pose"]) == 1 and int(diag["rejected.ego_stale"]) == 1, diag
    assert not [k for k in diag if k.startswith("rejected.") and not k.startswith("rejected.ego_")], diag


def test_the_ego_on_an_entry_reports_p_iy_and_the_ttcs_not_its_own_decision(tmp_path, scenario):
    """``predict_ego_decision`` false (default): the AV's own pass/yield is the planner's business."""
    offline = scenario["offline"]
    interacting = {k[2] for k in offline}
    ego_track = next(i for i, _ in Counter(k[1] for k in offline).most_common() if i not in interacting)
    online, typed, _diag = _ego_run(tmp_path, scenario, ego_track, bad_ego=False)
    want = {(t, "ego" if a == ego_track else a, b): v for (t, a, b), v in offline.items()}
    assert set(online) == set(want)
    mine = [k for k in online if k[1] == "ego"]
    assert len(mine) >= 5
    for k in mine:
        p, w = online[k], want[k]
        assert p["decision"] == "none" and p["p_pass"] is None and p["v_yield"] is None and "modes" not in p
        for f in ("p_interacting_yields", "ttc_target", "ttc_interacting", "s_target", "s_interacting"):
            assert p[f] is None if not np.isfinite(w[f]) else abs(p[f] - w[f]) <= TOL * max(1.0, abs(w[f]))
        assert typed[k].decision == "none" and math.isnan(typed[k].p_pass) and not typed[k].modes
    for k in set(online) - set(mine):
        _assert_close(online[k], want[k], k)
