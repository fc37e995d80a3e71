"""One rows function for every consumer: ``predict``'s CSV and the node's documents agree, with an ego and modes.

The node runs in this process (its own rclpy context and domain): a synthetic scenario's odometry,
one track as the ego on its own topic, is handed to its subscription callbacks in stamp order, and
every document it publishes is kept.  ``predict``'s table of the same track file
(:func:`~cpt_predictor.online.offline.predict_tracks`, batched for a pool) gives, through
:func:`~cpt_predictor.formats.prediction_rows.prediction_rows` with the node's options, the same
documents: the same pairs, fields, ego view and modes, the numbers to 1e-9; its CSV holds the same
rows' values.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections import defaultdict

import numpy as np
import pytest
from ros_tools_support import in_process_ros

from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.formats.modes import forecast_modes, forecast_paths
from cpt_predictor.formats.prediction_document import EGO_FIELDS, FLOAT_FIELDS, NO_DECISION, predictions_document
from cpt_predictor.formats.prediction_rows import RowOptions, prediction_rows
from cpt_predictor.formats.track_messages import stamp_ns
from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.online.offline import predict_tracks, write_predictions_csv
from cpt_predictor.scene.scene import Scene
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=40.0, seed=7)), tmp_path_factory.mktemp("rows"))
    tracks = read_tracks(files["tracks"])
    offline = predict_tracks(Scene.from_map(files["map"]).zones, load_model(default_model_path()), tracks, "x")
    # the ego: the track that is most often in a pair, as the target and as the interacting vehicle
    counts: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for k in offline.keys:
        counts[k.target_id][0] += 1
        counts[k.interacting_id][1] += 1
    ego = max(counts, key=lambda i: min(counts[i]))
    assert min(counts[ego]) > 0, "the scenario has no track that is both target and interacting vehicle"
    return files, tracks, offline, ego


def _node_documents(files, tracks, ego: str) -> list[str]:
    """Every document the node publishes for the scenario's odometry, ``ego`` on its own topic."""
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from cpt_predictor.ros.messages import odometry_messages
    from cpt_predictor.ros.node import CptPredictorNode

    with in_process_ros() as (context, nodes):
        node = CptPredictorNode(context=context, parameter_overrides=[
            Parameter("map_file", value=str(files["map"])), Parameter("use_ego_odometry", value=True),
            Parameter("ego_id", value=ego), Parameter("publish_modes", value=True),
            Parameter("publish_typed", value=False), Parameter("publish_predicted_objects", value=False)])
        nodes.append(node)
        docs: list[str] = []
        node.pub_predictions.publish = lambda msg: docs.append(msg.data)
        node.pub_predictions.get_subscription_count = lambda: 1  # a listener: the document is built for one only
        subs = {s.topic_name: s for s in node.subscriptions}
        order = np.argsort(tracks.timestamp_ms, kind="stable")
        col = {k: np.asarray(getattr(tracks, k))[order] for k in ("track_id", "x", "y", "psi_rad", "vx", "vy")}
        ns = stamp_ns(tracks.timestamp_ms[order])
        messages = odometry_messages(col["track_id"], ns, col["x"], col["y"], col["psi_rad"], col["vx"], col["vy"])
        is_ego = col["track_id"].astype(str) == ego
        held = []  # the ego's message of a stamp goes out after the objects' of that stamp
        for i, msg in enumerate(messages):
            if is_ego[i]:
                held.append(msg)
            else:
                subs["/cpt_predictor/input/odometry"].callback(serialize_message(msg))  # private names, unremapped
            if i + 1 == len(ns) or ns[i + 1] != ns[i]:
                for m in held:
                    subs["/cpt_predictor/input/ego_odometry"].callback(serialize_message(m))
                held = []
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:  # the quiet-frame timer processes the last frame
            executor.spin_once(timeout_sec=0.01)
        return docs


def test_the_node_publishes_predicts_rows_with_the_ego_and_the_modes(scenario):
    files, tracks, offline, ego = scenario
    docs = _node_documents(files, tracks, ego)
    scene = Scene.from_map(files["map"])
    options = RowOptions(ego_id=ego, predict_ego_decision=False,
                         mode_paths=forecast_paths(scene.zones, scene.lanelet_map), explanations=True)
    # the modes: forecast from the same windows, from each target's position in the track file
    where = {(str(i), int(t)): (x, y) for i, t, x, y in zip(tracks.track_id, tracks.timestamp_ms, tracks.x, tracks.y,
                                                              strict=True)}
    xy = np.array([where[(k.target_id, int(k.t_ms))] for k in offline.keys])
    modes = forecast_modes(offline.windows, load_model(default_model_path()), options.mode_output, options.mode_paths,
                           [k.zone_id for k in offline.keys], xy)
    rows = prediction_rows(offline.keys, offline.prediction, options, modes)
    by_stamp: dict[int, list[dict]] = defaultdict(list)
    for row in rows:
        by_stamp[row["timestamp_ms"]].append(row)
    expected = {stamp: predictions_document(stamp / 1000.0, frame) for stamp, frame in by_stamp.items()}
    published = {round(json.loads(d)["stamp"] * 1000): d for d in docs if '"pairs":[]' not in d}
    assert sorted(published) == sorted(expected)
    # The same pairs, fields, decisions, ego view and modes; the numbers to 1e-9 (a speed from an odometry
    # message comes through its body frame, predict's from the track file: the last bits may differ), the
    # modes' positions to their 1 mm rounding.
    for stamp in expected:
        _assert_close(json.loads(published[stamp]), json.loads(expected[stamp]), str(stamp))
    assert sum(published[t] == expected[t] for t in expected) > 0  # and many are the same text
    # what the ego's view did: its own decision not predicted, the conditionals on its pairs as I, modes elsewhere
    assert any(r["target_id"] == ego and r["decision"] == NO_DECISION and "modes" not in r for r in rows)
    assert any(r["interacting_id"] == ego and all(k in r for k in EGO_FIELDS) for r in rows)
    assert all("modes" in r for r in rows if r["target_id"] != ego)


def _assert_close(got, want, where) -> None:
    """Documents (parsed) with the same structure, strings and integers, and numbers within 1e-9."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and sorted(got) == sorted(want), (where, sorted(got), sorted(want))
        for k in want:
            _assert_close(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), (where, got, want)
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_close(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and not isinstance(got, str):
        tol = 1.1e-3 if ".modes" in where else 1e-9  # positions and s rounded to 1 mm
        assert got == pytest.approx(want, rel=1e-9, abs=tol), (where, got, want)
    else:
        assert got == want, (where, got, want)


def test_the_csv_holds_the_rows_of_the_same_function(scenario, tmp_path):
    _, _, offline, ego = scenario
    out = tmp_path / "p.csv"
    write_predictions_csv([offline], out, ego_id=ego)
    with open(out, newline="") as f:
        written = list(csv.DictReader(f))
    rows = offline.rows(RowOptions(ego_id=ego))
    assert len(written) == len(rows) > 0
    for w, r in zip(written, rows, strict=True):
        assert (w["timestamp_ms"], w["target_id"], w["interacting_id"]) == (
            str(r["timestamp_ms"]), r["target_id"], r["interacting_id"])
        assert [float(w[c]) for c in FLOAT_FIELDS] == pytest.approx([r[c] for c in FLOAT_FIELDS], nan_ok=True)
        for c in EGO_FIELDS:  # the ego's pairs as I carry them; the others nan
            assert (math.isnan(float(w[c])) if c not in r else float(w[c]) == pytest.approx(r[c], nan_ok=True))
