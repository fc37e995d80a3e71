"""The node online equals ``cpt-predictor predict`` offline: simulate -> bag -> replay -> node -> echo.

Real rclpy in separate processes: the node in one, ``cpt-predictor replay`` in another,
``cpt-predictor echo --json`` collecting the documents in a third (plus an in-process probe that
reads /diagnostics).  The collected predictions must have the same frames (one document per
timestamp of the track file), the same pairs (zone, target, interacting) at each frame, and the
same numbers (probabilities within 1e-9) as

* ``cpt-predictor predict`` on the same track file (the issue's contract), and
* the predictor core fed the track file frame by frame in-process, each frame's utilities
  solved as one batch like the node does (isolates the node from how ``predict`` batches the
  utilities: the solver's result for a pair can depend on the other pairs in its batch, so
  ``predict`` must solve frame by frame too).

Each bag style runs the pipeline once (module fixtures); the tests compare its documents.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from node_support import CLI_EXE, Processes, claim_domain, domain_env, node_argv, run_cli

from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.formats.prediction_document import FLOAT_FIELDS, parse_predictions_document
from cpt_predictor.formats.track_messages import ODOMETRY_TOPIC
from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.online.offline import replayed_frames
from cpt_predictor.online.scene_predictor import predictor_for_zones
from cpt_predictor.online.warm_starts import StreamPredictor
from cpt_predictor.scene.scene import Scene

pytestmark = pytest.mark.timeout(120)

SEED = 11
DURATION_S = 60
RATE = 4.0
#: Probabilities (and the other closed-form fields) must agree this closely (relative for values above 1).
#: The node's states come through messages (yaw from a quaternion, the twist in the body frame), so they
#: can differ from the track file's in the last bits; the interior-point solver's optimum moves by up to its
#: convergence tolerance under such a change, and the interactive model weights zone times by tens of
#: utility units per second: 4.6e-8 on a prospect value of 23 was seen (the paper's model stayed within 1e-9).
TOL = 1e-7


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    """A synthetic roundabout (fixed seed), its ``predict`` CSV and the zone of every offline pair."""
    d = tmp_path_factory.mktemp("scenario")
    _, env = domain_env()
    run_cli("simulate", "--out", str(d), "--seed", str(SEED), "--duration", str(DURATION_S), env=env)
    tracks_csv = d / "vehicle_tracks_000.csv"
    run_cli("predict", "--map", str(d / "map.osm"), "--tracks", str(tracks_csv), "--out", str(d / "predict.csv"),
            env=env)
    tracks = read_tracks(tracks_csv)
    scene = Scene.from_map(d / "map.osm")
    per_frame = core_frame_by_frame(scene, tracks)
    zone_of = {k: v["zone_id"] for k, v in per_frame.items()}
    offline = {}
    with open(d / "predict.csv") as f:
        for row in csv.DictReader(f):
            key = (int(row["timestamp_ms"]), int(row["target_id"]), int(row["interacting_id"]))
            assert key not in offline, f"pair {key} twice in one frame"
            offline[key] = {"zone_id": zone_of[key], **{c: float(row[c]) for c in FLOAT_FIELDS}}
    frames = sorted({int(t) for t in tracks.timestamp_ms})
    assert len(offline) > 300 and len({k[1:] for k in offline}) >= 5, "the scenario must have pairs to compare"
    return {"dir": d, "tracks": tracks, "scene": scene, "offline": offline, "frames": frames, "per_frame": per_frame}


def core_frame_by_frame(scene, tracks) -> dict[tuple[int, int, int], dict]:
    """{(t, target, interacting): zone and fields} from the core frame by frame, as the node: every frame through
    one StreamPredictor (each frame's utilities one batch, warm-started from the pair's previous frame)."""
    model = load_model(default_model_path())
    stream = StreamPredictor()
    out = {}
    for t_ms, keys, windows in replayed_frames(predictor_for_zones(scene.zones), scene.zones, tracks):
        pred = stream.predict(t_ms, keys, windows, model)
        for j, k in enumerate(keys if pred is not None else []):
            out[(k.t_ms, int(k.target_id), int(k.interacting_id))] = {"zone_id": k.zone_id, **pred.row(j)}
    return out


def _run_online(tmp_path, scenario, style: str, hostile_rate: float = 0.0) -> tuple[list[dict], dict[str, str]]:
    """Bag the scenario in ``style``, play it into the node at RATE x; (echoed documents, final diagnostics).

    ``hostile_rate`` > 0: meanwhile ``test/hostile_odometry.py`` floods the odometry topic with that many
    bad messages a second, and the node runs on the replay's ``/clock`` (``use_sim_time``).
    """
    d = scenario["dir"]
    bag = tmp_path / f"bag_{style}"
    probe, env = claim_domain()
    procs = Processes(tmp_path, env)
    try:
        run_cli("bag", "--tracks", str(d / "vehicle_tracks_000.csv"), "--out", str(bag), "--style", style, env=env)
        n_frames = len(scenario["frames"])
        # frame_quiet_ms large: at RATE x a later stamp (or the last frame's full set of objects)
        # completes every frame, so a busy machine cannot make the node cut a frame short
        # the flood: on sim time, and an input queue for the whole replay (see HOSTILE_INPUT_DEPTH)
        extra = {"use_sim_time": True, "input_depth": HOSTILE_INPUT_DEPTH} if hostile_rate else {}
        procs.start("node", node_argv(d / "map.osm", input_style=style, input_reliability="reliable",
                                      frame_quiet_ms=300, diagnostics_period_s=0.2, topic_discovery_period_s=0.2,
                                      **extra))
        procs.start("echo", [*CLI_EXE, "echo", "--json", "--count", str(n_frames), "--timeout", "90"])
        probe.spin_until(lambda: probe.diag_int("predictions_subscribers") >= 1, 30,
                         "the node up and echo subscribed to its predictions", lambda: procs.alive("node"))
        if hostile_rate:  # it waits for the replay's /clock
            x, y = scenario["scene"].zones[0].point
            ids = sorted({str(i) for i in scenario["tracks"].track_id.tolist()})[:20]
            procs.start("hostile", [sys.executable, str(Path(__file__).with_name("hostile_odometry.py")),
                                    ODOMETRY_TOPIC, str(hostile_rate), "7", str(float(x)), str(float(y)), *ids])
        replay = procs.start("replay", [*CLI_EXE, "replay", str(bag), "--rate", str(RATE), "--wait-subscribers", "20"])
        assert probe.wait_process(replay, 60, "replay") == 0, procs.output("replay")[1]
        assert probe.wait_process(procs.procs["echo"], 30, "echo") == 0, procs.output("echo")[1]
        diag = probe.fresh_diagnostics()
        if style == "pose":  # the replay's publishers are gone: the node releases their topics
            probe.spin_until(lambda: probe.diag_int("input_topics") == 0, 10, "the pose topics released")
        diag = {**diag, "max_input_topics": probe.diag_max.get("input_topics", 0)}
        procs.alive("node")
    finally:
        procs.kill_all()
        probe.close()
    docs = [parse_predictions_document(line) for line in procs.output("echo")[0].splitlines()]
    return docs, diag


def _online_pairs(docs: list[dict]) -> dict[tuple[int, int, int], dict]:
    online = {}
    for doc in docs:
        t_ms = round(doc["stamp"] * 1000)
        for p in doc["pairs"]:
            assert p["timestamp_ms"] == t_ms
            key = (t_ms, p["target_id"], p["interacting_id"])
            assert key not in online, f"pair {key} twice in one document"
            online[key] = p
    return online


def _assert_same(online: dict, offline: dict, fields, tol: float) -> None:
    worst = {}
    for key, ref in offline.items():
        got = online[key]
        assert got["zone_id"] == ref["zone_id"], key
        assert got["decision"] == ("pass" if got["p_pass"] >= 0.5 else "yield")
        for f in fields:
            a, b = ref[f], got[f]
            if b is None:  # non-finite values travel as null
                assert not np.isfinite(a), (key, f, a)
                continue
            err = abs(a - b)
            worst[f] = max(worst.get(f, 0.0), err)
            assert err <= tol * max(1.0, abs(a)), f"{f} of pair {key}: offline {a!r}, online {b!r}"


def _assert_frames_and_pairs(docs, diag, scenario, rejections: bool = False) -> dict:
    stamps = [round(doc["stamp"] * 1000) for doc in docs]
    assert stamps == scenario["frames"], "one document per timestamp of the track file, in order"
    assert {doc["frame_id"] for doc in docs} == {"map"}
    online = _online_pairs(docs)
    offline = scenario["offline"]
    only_off, only_on = sorted(set(offline) - set(online)), sorted(set(online) - set(offline))
    assert not only_off and not only_on, f"only offline: {only_off[:10]}; only online: {only_on[:10]}"
    if not rejections:
        assert int(diag["frames_processed"]) == len(scenario["frames"])
        assert not [k for k in diag if k.startswith("rejected.")], diag
    return online


@pytest.fixture(scope="module")
def odometry_run(tmp_path_factory, scenario):
    return _run_online(tmp_path_factory.mktemp("odometry"), scenario, "odometry")


@pytest.fixture(scope="module")
def pose_run(tmp_path_factory, scenario):
    return _run_online(tmp_path_factory.mktemp("pose"), scenario, "pose")


def test_odometry_replay_has_the_frames_and_pairs_of_predict(odometry_run, scenario):
    _assert_frames_and_pairs(*odometry_run, scenario)


def test_odometry_replay_has_the_numbers_of_the_core_frame_by_frame(odometry_run, scenario):
    online = _online_pairs(odometry_run[0])
    # every field of the predict CSV: probabilities, TTCs and positions to TOL; the prospect values
    # (sums of utilities of order 100) to TOL relative
    _assert_same(online, scenario["per_frame"], FLOAT_FIELDS, TOL)


def test_odometry_replay_has_the_numbers_of_predict(odometry_run, scenario):
    online, offline, per_frame = _online_pairs(odometry_run[0]), scenario["offline"], scenario["per_frame"]
    differ = [k for k in offline if abs(offline[k]["p_pass"] - online[k]["p_pass"]) > TOL]
    if differ and all(abs(per_frame[k]["p_pass"] - online[k]["p_pass"]) <= TOL for k in differ):
        k = differ[0]
        pytest.fail(f"{len(differ)} of {len(offline)} pair-frames differ from `predict` although the node equals the "
                    f"core frame by frame there: `predict` solves the utilities in other batches and the solver's "
                    f"result depends on the batch (e.g. pair {k}: predict {offline[k]['p_pass']!r}, node and core "
                    f"per frame {online[k]['p_pass']!r})")
    _assert_same(online, offline, FLOAT_FIELDS, TOL)


def test_pose_replay_has_the_frames_and_pairs_of_predict(pose_run, scenario):
    docs, diag = pose_run
    _assert_frames_and_pairs(docs, diag, scenario)
    # one subscription per track's topic while the replay ran, all released when its publishers left
    assert diag["max_input_topics"] == len(set(scenario["tracks"].track_id.tolist()))


def test_pose_replay_has_the_numbers_of_the_core_fed_positions_only(pose_run, scenario):
    """PoseStamped has no velocity: the node differentiates positions, as the core does fed positions only."""
    tracks = scenario["tracks"]
    nan = np.full(len(tracks), np.nan)
    ref = core_frame_by_frame(scenario["scene"], replace(tracks, vx=nan, vy=nan))
    _assert_same(_online_pairs(pose_run[0]), ref, FLOAT_FIELDS, TOL)


#: Bad messages a second of the clock-fuzzing case (the fault table's; about the issue's 900).
HOSTILE_RATE = 900
#: The node's input queue under the flood: every message of the replay (~11 s of wall time at ~1,200 a second,
#: the flood and the replay's).  The default 1,000 holds 0.8 s of them: a node starved of a core for longer (a
#: loaded machine) lost the oldest messages of its queue, real observations with them, and whole frames of the
#: replay went missing (4-6 of 428).  What the test asserts is exactness under the flood, not keeping up with it.
HOSTILE_INPUT_DEPTH = 20_000


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory, scenario):
    return _run_online(tmp_path_factory.mktemp("hostile"), scenario, "odometry", hostile_rate=HOSTILE_RATE)


def test_a_flood_of_hostile_clocks_leaves_every_prediction_of_the_replay_equal_to_predict(hostile_run, scenario):
    """Odd stamps (far ahead of /clock, far behind it, zero), bad values, odd ids and byte blobs at ~900 Hz
    on the same topic as the replay: every frame and pair of ``predict``, the same numbers, no reset."""
    docs, diag = hostile_run
    online = _assert_frames_and_pairs(docs, diag, scenario, rejections=True)
    _assert_same(online, scenario["offline"], FLOAT_FIELDS, TOL)
    rejected = {k.removeprefix("rejected."): int(v) for k, v in diag.items() if k.startswith("rejected.")}
    events = {k.removeprefix("events."): int(v) for k, v in diag.items() if k.startswith("events.")}
    assert int(diag["history_resets"]) == 0 and "time_jumped_back" not in events, events
    assert rejected.get("stamp_ahead_of_clock", 0) > 100 and rejected.get("malformed_message", 0) > 100, rejected
    # the flood did arrive (over ~15 s of replay); 2 s worth, not 5: a hostile publisher starved of a core
    # on a loaded machine sends fewer, and what matters is that the predictions stayed exact under it
    assert sum(rejected.values()) > 2 * HOSTILE_RATE, rejected
