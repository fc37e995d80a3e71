"""Offline prediction in batches (and on a process pool) gives the one-batch predictions."""

from __future__ import annotations

import csv
import math
from dataclasses import fields

import numpy as np
import pytest
from offline_support import predict_batches, replay_tracks, window_batches

from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.formats.prediction_rows import RowOptions
from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.online.offline import CSV_COLUMNS, EGO_COLUMNS, format_float, predict_tracks, write_predictions_csv
from cpt_predictor.scene.scene import Scene
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario
from cpt_predictor.training import make_executor

#: The solver is batch independent (a non-positive-definite Newton block gets its ridge alone), so
#: any batching gives the same numbers to the last bit -- on one machine (same CPU and libraries, all
#: batchings run here); across CPUs the numbers differ in the last bits (docs/reproducibility.md).
TOL = 0.0


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=60.0, seed=4)), tmp_path_factory.mktemp("b"))
    scene = Scene.from_map(files["map"])
    tracks = read_tracks(files["tracks"])
    keys, windows, _, _ = replay_tracks(scene.zones, tracks)
    assert windows is not None and len(keys) > 100
    return scene, tracks, windows


def test_window_batches_cover_every_pair_in_order(replayed):
    _, _, w = replayed
    parts = list(window_batches(w, 64))
    assert [len(p.s_T) for p in parts[:-1]] == [64] * (len(parts) - 1) and 0 < len(parts[-1].s_T) <= 64
    np.testing.assert_array_equal(np.concatenate([p.s_I for p in parts]), w.s_I)
    np.testing.assert_array_equal(np.concatenate([p.stop_line_s for p in parts]), w.stop_line_s)
    with pytest.raises(ValueError, match="batch = 0"):
        list(window_batches(w, 0))


@pytest.mark.timeout(120)
def test_batched_and_pooled_predictions_equal_one_batch(replayed):
    _, _, w = replayed
    model = load_model(default_model_path())
    one = predict_batches(w, model, batch=10**9)
    small = predict_batches(w, model, batch=16)
    for f in fields(one):
        np.testing.assert_allclose(getattr(small, f.name), getattr(one, f.name), rtol=0, atol=TOL, err_msg=f.name)
    executor = make_executor(workers=2)
    try:
        pooled = predict_batches(w, model, executor, batch=16)
    finally:
        executor.shutdown()
    for f in fields(one):  # the same batches on other processes: bit for bit
        np.testing.assert_array_equal(getattr(pooled, f.name), getattr(small, f.name), err_msg=f.name)
    assert np.all((one.p_pass >= 0) & (one.p_pass <= 1))


def test_predict_tracks_batches_the_replayed_pairs(replayed, tmp_path):
    scene, tracks, w = replayed
    model = load_model(default_model_path())
    table = predict_tracks(scene.zones, model, tracks, "sim", batch=64)
    assert len(table) == len(w.s_T) == len(table.prediction.p_pass)
    np.testing.assert_array_equal(table.prediction.s_target, w.s_T[:, -1])
    # the CSV is the table's rows, cell by cell (floats in format_float)
    path = tmp_path / "p.csv"
    assert write_predictions_csv([table], path) == len(table)
    with open(path, newline="", encoding="utf-8") as f:
        written = list(csv.reader(f))
    assert written[0] == list(CSV_COLUMNS)
    cell = {str: str, int: str, float: format_float}
    assert written[1:] == [[cell[type(r[c])](r[c]) for c in CSV_COLUMNS] for r in table.rows()]
    # with an ego (predict --ego-id): its conditionals on its pairs as the interacting vehicle, nan elsewhere
    ego = max({k.interacting_id for k in table.keys}, key=[k.interacting_id for k in table.keys].count)
    assert write_predictions_csv([table], path, ego_id=ego) == len(table)
    with open(path, newline="", encoding="utf-8") as f:
        written = list(csv.reader(f))
    columns = (*CSV_COLUMNS, *EGO_COLUMNS)
    assert written[0] == list(columns)
    rows = table.rows(RowOptions(ego_id=ego))
    assert written[1:] == [[cell[type(r.get(c, math.nan))](r.get(c, math.nan)) for c in columns] for r in rows]
    assert any(r["interacting_id"] == ego for r in rows) and any(r["interacting_id"] != ego for r in rows)
