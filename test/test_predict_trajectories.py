"""``predict --trajectories FILE``: the pair-frames' two modes next to an unchanged predictions CSV."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from cpt_predictor.cli import main
from cpt_predictor.online.offline import TRAJECTORY_COLUMNS


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--out", str(d), "--seed", "7", "--duration", "40"]) == 0
    return str(d / "map.osm"), str(d / "vehicle_tracks_000.csv")


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_trajectories_file_and_an_unchanged_predictions_csv(recording, tmp_path):
    map_path, tracks = recording
    plain, with_modes, modes = tmp_path / "plain.csv", tmp_path / "with.csv", tmp_path / "modes.csv"
    common = ["predict", "--map", map_path, "--tracks", tracks, "--workers", "1"]
    assert main([*common, "--out", str(plain)]) == 0
    assert main([*common, "--out", str(with_modes), "--trajectories", str(modes), "--mode-horizon", "6",
                 "--mode-step", "0.5"]) == 0
    assert plain.read_bytes() == with_modes.read_bytes()
    preds, rows = _rows(plain), _rows(modes)
    assert tuple(rows[0]) == TRAJECTORY_COLUMNS
    n = 12  # 6 s at 0.5 s
    assert len(preds) > 0 and len(rows) == 2 * n * len(preds)
    for i, p in enumerate(preds):
        block = rows[2 * n * i: 2 * n * (i + 1)]
        key = (p["file"], p["timestamp_ms"], p["target_id"], p["interacting_id"])
        assert {(r["file"], r["timestamp_ms"], r["target_id"], r["interacting_id"]) for r in block} == {key}
        assert [r["decision"] for r in block] == ["pass"] * n + ["yield"] * n
        assert [int(r["k"]) for r in block] == [*range(1, n + 1)] * 2
        np.testing.assert_allclose([float(r["t_s"]) for r in block[:n]], np.arange(1, n + 1) * 0.5)
        assert [r["t_s"] for r in block[:3]] == ["0.500000", "1.000000", "1.500000"]  # k step, not 1.5000000000000002
        assert {r["probability"] for r in block[:n]} == {p["p_pass"]}
        assert {r["probability"] for r in block[n:]} == {p["p_yield"]}
        s_pass = np.array([float(r["s"]) for r in block[:n]])
        s_yield = np.array([float(r["s"]) for r in block[n:]])
        # the modes start from the present position (s_target) and never reverse
        assert abs(s_pass[0] - float(p["s_target"])) < 6.0 and abs(s_yield[0] - float(p["s_target"])) < 6.0
        assert np.all(np.diff(s_pass) >= -1e-9) and np.all(np.diff(s_yield) >= -1e-9)
        xy = np.array([[float(r["x"]), float(r["y"])] for r in block])
        assert np.isfinite(xy).all()
        # consecutive points are as far apart on the map as along the path (within the lateral offset)
        step = np.linalg.norm(np.diff(xy[:n], axis=0), axis=1)
        assert np.all(np.abs(step - np.diff(s_pass)) < 0.5)


def test_a_bad_mode_horizon_is_refused(recording, tmp_path, capsys):
    map_path, tracks = recording
    code = main(["predict", "--map", map_path, "--tracks", tracks, "--out", str(tmp_path / "p.csv"),
                 "--trajectories", str(tmp_path / "m.csv"), "--mode-horizon", "2", "--mode-step", "0.3"])
    assert code == 1 and "whole number" in capsys.readouterr().err
    assert not (tmp_path / "p.csv").exists()


def test_trajectories_take_one_track_file(recording, tmp_path, capsys):
    map_path, tracks = recording
    code = main(["predict", "--map", map_path, "--tracks", tracks, tracks, "--out", str(tmp_path / "d"),
                 "--trajectories", str(tmp_path / "m.csv"), "--no-progress"])
    assert code == 1 and "--trajectories takes one --tracks file" in capsys.readouterr().err
