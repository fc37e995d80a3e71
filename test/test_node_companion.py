"""Companion mode (``input_style: autoware_predicted``): an upstream predictor's PredictedObjects in, the same
message out with the conflict-point targets' paths replaced by CPT's pass / yield modes.

Real rclpy processes on a stream made from a recording (the synthetic roundabout of ``simulate``): every
frame is an upstream ``PredictedObjects`` as a lane-following predictor sends it (each vehicle with one
straight constant-velocity path, a pedestrian too). Out must come, for every frame: every upstream object
in the upstream order, the non-targets byte for byte as they came, each target with its two modes whose
confidences are the document's P(pass) / P(yield); the document's numbers are those of ``cpt-predictor
predict`` on the same track file.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from node_support import Processes, claim_domain, domain_env, node_argv, run_cli

pytest.importorskip("autoware_perception_msgs.msg", reason="the interface packages are not built or not sourced "
                    "(scripts/bootstrap.sh, scripts/ros_env.sh)")

from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.formats.predicted_objects_cdr import ObjectRecord, PathRecord, PredictedObjectsRecord, decode, encode
from cpt_predictor.formats.prediction_document import FLOAT_FIELDS
from cpt_predictor.formats.topics import DEFAULT_TOPICS
from cpt_predictor.ros.autoware_output import first_arrival

pytestmark = pytest.mark.timeout(180)

SEED, DURATION_S = 7, 40
WALL_DT = 0.025  # 4x real time
TOL = 1e-7
UPSTREAM = DEFAULT_TOPICS["~/input/predicted_objects"]
OUTPUT = DEFAULT_TOPICS["~/output/objects"]
PEDESTRIAN = 7
TIMES = np.arange(1, 31) * 0.1


def _uuid(track_id: int) -> bytes:
    return int(track_id).to_bytes(16, "big")


def _upstream_frames(tracks) -> list[tuple[int, PredictedObjectsRecord]]:
    order = np.lexsort((tracks.track_id, tracks.timestamp_ms))
    t = tracks.timestamp_ms[order]
    out = []
    for stamp in np.unique(t):
        objects = []
        for i in order[t == stamp]:
            x, y, psi, vx, vy = (float(tracks.x[i]), float(tracks.y[i]), float(tracks.psi_rad[i]), float(tracks.vx[i]),
                                 float(tracks.vy[i]))
            qz, qw = math.sin(psi / 2), math.cos(psi / 2)
            poses = np.column_stack([x + vx * TIMES, y + vy * TIMES, np.zeros(30), np.zeros(30), np.zeros(30),
                                     np.full(30, qz), np.full(30, qw)])
            objects.append(ObjectRecord(uuid=_uuid(int(tracks.track_id[i])), existence_probability=0.9,
                                        classification=[(1, 0.8), (2, 0.2)], pose=np.array([x, y, 0.0, 0, 0, qz, qw]),
                                        twist=np.array([math.hypot(vx, vy), 0, 0, 0, 0, 0.05]),
                                        pose_covariance=np.full(36, 0.01), paths=[PathRecord(poses, (0, 10**8), 1.0)],
                                        dimensions=np.array([4.2, 1.7, 1.5])))
        first = order[t == stamp][0]
        walker = ObjectRecord(uuid=bytes(range(16)), classification=[(PEDESTRIAN, 0.95)],
                              pose=np.array([float(tracks.x[first]) + 3, float(tracks.y[first]), 0, 0, 0, 0, 1.0]),
                              paths=[PathRecord(np.zeros((30, 7)), (0, 10**8), 1.0)],
                              dimensions=np.array([0.5, 0.5, 1.7]))
        objects.insert(len(objects) // 2, walker)  # somewhere in the middle: the order must survive
        sec, ms = divmod(int(stamp), 1000)
        # as it goes over the wire (float32 fields rounded): what the node reads and must give back
        out.append((int(stamp), decode(encode(PredictedObjectsRecord(sec, ms * 1_000_000, "map", objects)))))
    return out


def _alone(rec: ObjectRecord) -> bytes:
    return encode(PredictedObjectsRecord(0, 0, "map", [rec]))


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    d = tmp_path_factory.mktemp("companion")
    _, env = domain_env()
    run_cli("simulate", "--out", str(d), "--seed", str(SEED), "--duration", str(DURATION_S), env=env, timeout=180)
    tracks_csv = d / "vehicle_tracks_000.csv"
    run_cli("predict", "--map", str(d / "map.osm"), "--tracks", str(tracks_csv), "--out", str(d / "predict.csv"),
            env=env, timeout=180)
    with open(d / "predict.csv") as f:
        offline = {(int(r["timestamp_ms"]), r["target_id"], r["interacting_id"]): {c: float(r[c]) for c in FLOAT_FIELDS}
                   for r in csv.DictReader(f)}
    assert len(offline) > 30
    return {"dir": d, "tracks": read_tracks(tracks_csv), "offline": offline}


def test_the_companion_republishes_every_object_and_replaces_only_the_targets_paths(tmp_path, scenario):
    from autoware_perception_msgs.msg import PredictedObjects
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    frames = _upstream_frames(scenario["tracks"])
    probe, env = claim_domain()
    procs = Processes(tmp_path, env)
    outputs: dict[int, bytes] = {}
    try:
        procs.start("node", node_argv(scenario["dir"] / "map.osm", input_style="autoware_predicted",
                                      input_reliability="reliable", frame_quiet_ms=300, diagnostics_period_s=0.2))
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        probe.subscribe_predictions()

        def on_output(raw: bytes) -> None:
            msg = decode(raw)
            outputs[msg.sec * 1000 + msg.nanosec // 10**6] = raw

        probe.node.create_subscription(PredictedObjects, OUTPUT, on_output, qos, raw=True)
        pub = probe.node.create_publisher(PredictedObjects, UPSTREAM, qos)
        probe.spin_until(lambda: pub.get_subscription_count() >= 1 and probe.diag_int("predictions_subscribers") >= 1,
                         90, "the node subscribed and matched", lambda: procs.alive("node"))
        probe.spin_until(lambda: probe.node.count_publishers(OUTPUT) >= 1, 30, "the node's output")
        for _, rec in frames:
            pub.publish(encode(rec))
            probe.spin(WALL_DT)
        last = frames[-1][0]
        probe.spin_until(lambda: last in outputs and any(round(d["stamp"] * 1000) == last for d in probe.docs), 30,
                         "the last frame's output", lambda: procs.alive("node"))
        diag = probe.fresh_diagnostics(15)
    finally:
        procs.kill_all()
        probe.close()
    hexes = {_uuid(i).hex(): str(i) for i in set(scenario["tracks"].track_id.tolist())}
    docs = {round(d["stamp"] * 1000): d for d in probe.docs}
    online = {(p["timestamp_ms"], hexes[p["target_id"]], hexes[p["interacting_id"]]): p
              for d in probe.docs for p in d["pairs"]}
    assert set(online) == set(scenario["offline"])
    for key, want in scenario["offline"].items():
        for f in FLOAT_FIELDS:
            got = online[key][f]
            assert (got is None and not math.isfinite(want[f])) or abs(got - want[f]) <= TOL * max(1.0, abs(want[f]))
    assert set(outputs) == {t for t, _ in frames}, "every upstream message is republished"
    replaced = kept = 0
    for stamp, rec in frames:
        out = decode(outputs[stamp])
        assert [o.uuid for o in out.objects] == [o.uuid for o in rec.objects]
        targets = first_arrival(docs[stamp]["pairs"] if stamp in docs else [])
        for a, b in zip(rec.objects, out.objects, strict=True):
            row = targets.get(a.uuid.hex())
            if row is None:
                assert _alone(a) == _alone(b), "an object that is not a target comes out as it came"
                kept += 1
            else:
                assert [p.confidence for p in b.paths] == pytest.approx([row["p_pass"], row["p_yield"]], abs=1e-6)
                assert all(len(p.poses) == 30 for p in b.paths) and len(a.paths) == 1
                np.testing.assert_allclose(b.paths[0].poses[:, 0], row["modes"][0]["x"], atol=1e-6)
                assert (b.classification, b.existence_probability) == (a.classification, a.existence_probability)
                np.testing.assert_array_equal(b.pose_covariance, a.pose_covariance)
                replaced += 1
    assert replaced >= 20 and kept > replaced
    assert int(diag["skipped.not_a_vehicle"]) == len(frames)
    assert not [k for k in diag if k.startswith("rejected.")], diag
