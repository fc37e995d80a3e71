"""predict per run of a pair (online.offline.predict_tracks) gives the node's frame-by-frame numbers, warm starts
included, for any grouping of the runs into tasks and on a process pool: bit for bit on one machine."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from cpt_predictor.data.tracks import COLUMNS, TrackTable, read_tracks
from cpt_predictor.executors import make_executor
from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.online.offline import predict_tracks, replayed_frames
from cpt_predictor.online.scene_predictor import predictor_for_zones
from cpt_predictor.online.warm_starts import SolverMemory, SolverStats, pair_id
from cpt_predictor.pair.pair_model import PairInputs, predict_from_inputs
from cpt_predictor.scene.scene import Scene
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=60.0, seed=4)), tmp_path_factory.mktemp("w"))
    scene, tracks, model = Scene.from_map(files["map"]), read_tracks(files["tracks"]), load_model(default_model_path())
    # the target of the longest run of a pair loses three samples in its middle: its pairs end and start again
    runs: dict = {}
    for _, frame_keys, _ in replayed_frames(predictor_for_zones(scene.zones), scene.zones, tracks):
        for k in frame_keys:
            runs.setdefault(pair_id(k), []).append(k.t_ms)
    pid, times = max(runs.items(), key=lambda kv: len(kv[1]))
    middle = times[len(times) // 2]
    drop = (tracks.track_id == int(pid[1])) & (np.abs(tracks.timestamp_ms - middle) <= 100)
    keep = ~drop
    cut = TrackTable(**{c: getattr(tracks, c)[keep] for c in COLUMNS})
    return scene, cut, model


def _frame_by_frame(scene, tracks, model):
    """The node's way: one SolverMemory, the frames in order, each frame's previous frame its predecessor."""
    memory, previous, keys, parts = SolverMemory(), -1, [], []
    for t_ms, frame_keys, windows in replayed_frames(predictor_for_zones(scene.zones), scene.zones, tracks):
        if windows is not None:
            parts.append(memory.inputs(frame_keys, windows, model.utility, previous))
            keys += frame_keys
        previous = t_ms
    return keys, predict_from_inputs(PairInputs.concat(parts), model.cpt, model.interaction, model.route), memory.stats


def _assert_same(a, b):
    for f in fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


@pytest.mark.timeout(180)
def test_predict_per_run_equals_frame_by_frame_for_any_grouping(recording):
    scene, tracks, model = recording
    keys, node_like, node_stats = _frame_by_frame(scene, tracks, model)
    assert node_stats.warm_pair_frames > 0.8 * node_stats.pair_frames  # most pair-frames continue a run
    stats = SolverStats()
    one = predict_tracks(scene.zones, model, tracks, "sim", stats=stats)
    assert one.keys == keys
    _assert_same(one.prediction, node_like)
    # the same warm starts (the iterations differ: identical problems of one batch are solved once)
    assert stats.pair_frames == node_stats.pair_frames and (stats.warm == node_stats.warm).all()
    # a pair that leaves its zone's range and comes back: two runs, each cold at its start
    runs = {}
    for k in keys:
        runs.setdefault(pair_id(k), []).append(k.t_ms)
    assert any(np.any(np.diff(t) > 100) for t in runs.values())
    executor = make_executor(workers=2)
    try:
        pooled = predict_tracks(scene.zones, model, tracks, "sim", executor=executor, batch=64)
    finally:
        executor.shutdown()
    assert pooled.keys == keys
    _assert_same(pooled.prediction, node_like)
