"""Offline evaluation of the predicted trajectories (the pair's two modes) on small synthetic data."""

from __future__ import annotations

import numpy as np
import pytest
from evaluation_synthetic import synthetic_frames

from cpt_predictor.data.path_tracks import PathTrack
from cpt_predictor.evaluation.observed_futures import frame_futures, frames_and_futures, observed_future
from cpt_predictor.evaluation.trajectories import (
    PREDICTORS,
    SPLITS,
    constant_acceleration,
    evaluate_model_trajectories,
    evaluate_modes,
    longitudinal_threshold,
    misses,
    table_times,
)


def _track(s, on=None, t0=0, step=100):
    s = np.asarray(s, dtype=float)
    t = t0 + step * np.arange(len(s))
    return PathTrack(1, t.astype(np.int64), np.ones(len(s), bool) if on is None else np.asarray(on), s, 0 * s, 0 * s)


def test_observed_future_is_the_prefix_on_the_path():
    s = np.arange(20, dtype=float) - 10.0
    on = np.ones(20, bool)
    on[12:] = False  # leaves the path at sample 12 for good
    f = observed_future(_track(s, on), np.array([500, 1800]), 100.0, 5)
    np.testing.assert_array_equal(f[0], s[6:11])
    assert np.isnan(f[1]).all()  # after the last on-path sample nothing is observed
    # half steps interpolate; a jump back (projection past the path's end) ends the future
    jump = s.copy()
    jump[8:] -= 15.0
    g = observed_future(_track(jump), np.array([500]), 50.0, 6)
    np.testing.assert_allclose(g[0, :4], [-4.5, -4.0, -3.5, -3.0])
    assert np.isnan(g[0, 4:]).all()
    # a short off-path flicker is bridged as in the extraction
    flick = np.ones(20, bool)
    flick[7] = False
    np.testing.assert_array_equal(observed_future(_track(s, flick), np.array([500]), 100.0, 5)[0], s[6:11])


def test_constant_acceleration_stops_at_zero_speed():
    t = np.arange(1, 31) * 0.1
    s = constant_acceleration(np.array([-20.0, -20.0]), np.array([4.0, 4.0]), np.array([-2.0, 1.0]), t)
    assert s[0].max() == pytest.approx(-20.0 + 4.0**2 / 4.0)  # stops after 2 s at v^2 / 2a
    np.testing.assert_allclose(s[0, 19:], -16.0)
    np.testing.assert_allclose(s[1], -20.0 + 4.0 * t + 0.5 * t**2)


def test_table_times_and_the_horizon():
    assert table_times(0.1, 30) == [(1.0, 10), (2.0, 20), (3.0, 30)]
    assert table_times(0.1, 25) == [(1.0, 10), (2.0, 20), (2.5, 25)]
    assert table_times(0.2, 40)[-1] == (8.0, 40)


def test_errors_of_each_predictor_on_known_truths():
    frames = synthetic_frames(n_pairs=12, seed=1)
    n, dt = 30, 0.1
    t = np.arange(1, n + 1) * dt
    s0, v0 = frames.s_T[:, -1], frames.v_T[:, -1]
    s_pass = s0[:, None] + v0[:, None] * t
    s_yield = s_pass - 0.5 * t**2  # 1 m/s^2 behind
    truth = np.where(frames.label_pass[:, None], s_pass, s_yield)
    truth[::4, 25:] = np.nan  # some futures end before the horizon
    p_pass = np.where(frames.label_pass, 0.9, 0.1)
    p_pass[2] = 1.0 - p_pass[2]  # one wrong decision (observed to the horizon)
    p_pass[1] = np.nan  # one frame without modes
    ev = evaluate_modes(frames, truth, s_pass, s_yield, p_pass, dt)
    rows = {(r["split"], r["t_s"], r["predictor"]): r for r in ev.rows}
    assert ev.dropped == 1 and ev.frames == len(frames) - 1
    assert {r["split"] for r in ev.rows} == set(SPLITS) and {r["metric"] for r in ev.rows} == {"path"}
    assert {r["predictor"] for r in ev.rows} == set(PREDICTORS) - {"outcome trajectories (before)"}
    assert {r["t_s"] for r in ev.rows} == {1.0, 2.0, 3.0}  # the path table's times within the horizon
    for split in SPLITS:
        for time in (1.0, 2.0, 3.0):
            assert rows[(split, time, "mode of the true decision")]["ade_m"] == pytest.approx(0.0, abs=1e-12)
            assert rows[(split, time, "best of two modes")]["fde_m"] == pytest.approx(0.0, abs=1e-12)
    # the passed frames move at constant speed: the pass mode and constant velocity are exact there
    assert rows[("passed", 2.0, "constant velocity")]["ade_m"] == pytest.approx(0.0, abs=1e-9)
    assert rows[("yielded", 3.0, "pass mode")]["fde_m"] == pytest.approx(0.5 * 9.0)
    assert rows[("yielded", 1.0, "pass mode")]["ade_m"] == pytest.approx(np.mean(0.5 * t[:10] ** 2))
    # the horizon counts only the frames observed that far; the total is the sum of the splits
    seen = np.isfinite(p_pass) & np.isfinite(truth[:, -1])
    assert rows[("all", 3.0, "pass mode")]["frames"] == ev.observed[3.0] == seen.sum()
    assert rows[("all", 1.0, "pass mode")]["frames"] == (
        rows[("passed", 1.0, "pass mode")]["frames"] + rows[("yielded", 1.0, "pass mode")]["frames"])
    # the wrong decision costs the most likely mode
    assert rows[("all", 3.0, "most likely mode")]["ade_m"] > 0.0
    lines = ev.table_lines()
    assert len(lines) == 2 + len(SPLITS) * len(PREDICTORS) and "ADE / FDE 3 s" in lines[0]


def test_end_to_end_on_a_simulated_roundabout(tmp_path):
    from cpt_predictor.model.model_file import load_model
    from cpt_predictor.scene import Scene
    from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario

    files = write_scenario(simulate_scenario(ScenarioConfig(kind="roundabout", duration_s=60.0, seed=3)), tmp_path)
    data = frames_and_futures(str(files["map"]), [str(files["tracks"])], progress=False)
    assert len(data.frames) > 0 and set(data.positions) == {(f, int(t)) for f, t in
                                                            zip(data.frames.file, data.frames.target_id, strict=True)}
    # the forecast paths: the zones' merging paths, the same up to their ends, then on along the ring's lanes
    for zone in Scene.from_map(str(files["map"])).zones:
        ext, own = data.paths[zone.id], zone.merging
        assert ext.s_end > own.s_end + 30.0
        s = np.linspace(own.s_start, own.s_end, 40)
        np.testing.assert_allclose(ext.point_at(s), own.point_at(s), atol=1e-9)
        assert np.abs(np.diff(np.unwrap(ext.heading_at(np.linspace(own.s_end, ext.s_end, 200))))).max() < 0.3
    frames = data.frames.subset(np.arange(0, len(data.frames), 7))  # a few frames keep the test small
    data = data._replace(frames=frames)
    model = load_model("config/cpt_params.yaml")
    futures = frame_futures(frames, data.tracks, 0.1, 30)
    # the observed future continues the window: one step of the case's own samples
    assert np.all(np.abs(futures[:, 0] - frames.s_T[:, -1]) < 2.0)
    ev = evaluate_model_trajectories(data, model, horizon_s=5.0)  # one file: the model's own mode parameters
    assert ev.frames + ev.dropped == len(frames) and not ev.fold_parameters
    rows = {(r["metric"], r["split"], r["t_s"], r["predictor"]): r for r in ev.rows}
    r = rows[("path", "all", 1.0, "best of two modes")]
    assert r["frames"] > 0 and 0.0 <= r["ade_m"] <= rows[("path", "all", 1.0, "most likely mode")]["ade_m"] + 1e-12
    miss = rows[("map", "all", 3.0, "best of two modes")]["miss_rate"]
    assert 0.0 <= miss <= rows[("map", "all", 3.0, "most likely mode")]["miss_rate"] <= 1.0
    assert rows[("map", "all", 1.0, "observed s on the path")]["ade_m"] < 1.0
    md, tidy = ev.write(tmp_path / "out")
    assert "best of two modes" in md.read_text() and tidy.read_text().startswith("metric,split,t_s,predictor")


def test_miss_rule_of_the_interaction_challenge():
    np.testing.assert_allclose(longitudinal_threshold(np.array([0.0, 1.4, 6.2, 11.0, 20.0])), [1.0, 1.0, 1.5, 2.0, 2.0])
    # heading along +y: x is lateral, y longitudinal
    x, y, psi = np.zeros(4), np.zeros(4), np.full(4, np.pi / 2)
    got = misses(np.array([0.9, 1.1, 0.0, 0.0]), np.array([0.0, 0.0, 1.4, 1.6]), x, y, psi, np.full(4, 6.2))
    np.testing.assert_array_equal(got, [False, True, False, True])


def test_evaluate_command_writes_the_trajectory_table(tmp_path, capsys):
    from cpt_predictor.cli import main

    sim = tmp_path / "sim"
    assert main(["simulate", "--out", str(sim), "--seed", "3", "--duration", "60"]) == 0
    out = tmp_path / "out"
    assert main(["evaluate", "--map", str(sim / "map.osm"), "--tracks", str(sim / "vehicle_tracks_000.csv"),
                 "--only-trajectories", "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    text = (out / "trajectories.md").read_text()
    assert "| all (frames" in text and "constant acceleration" in text and not (out / "report.md").exists()
    assert main(["evaluate", "--frames", str(tmp_path / "f.npz"), "--trajectories", "--out", str(out)]) == 1
    assert "needs the recordings" in capsys.readouterr().err
