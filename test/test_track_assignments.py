"""Offline path assignment of a whole file cuts its search radius to what can be on a path: the same assignments."""

from __future__ import annotations

import numpy as np
from scene_test_maps import drive_route, junction_map, track_table

import cpt_predictor.online.scene_predictor as scene_predictor
from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.online.scene_predictor import track_assignments
from cpt_predictor.scene.scene import Scene
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario


def _uncut(monkeypatch, zones, tracks):
    with monkeypatch.context() as m:
        m.setattr(scene_predictor, "_near_enough", lambda path, params: params)
        return track_assignments(zones, tracks)


def test_a_roundabout_file_is_assigned_as_with_the_full_radius(tmp_path, monkeypatch):
    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=40.0, seed=5)), tmp_path)
    scene, tracks = Scene.from_map(files["map"]), read_tracks(files["tracks"])
    cut = track_assignments(scene.zones, tracks)
    assert cut == _uncut(monkeypatch, scene.zones, tracks)
    assert sum(map(len, cut)) > 100


def test_junction_lanes_with_their_widths_are_assigned_as_with_the_full_radius(tmp_path, monkeypatch):
    f, ids, _ = junction_map(tmp_path / "junction.osm")
    scene = Scene.from_map(f)
    assert any(p.half_width > 0 for z in scene.zones for p in (z.merging, z.circulating))
    cars = [drive_route(scene.lanelet_map, ids, route, speed, 0, 150, tid) for tid, (route, speed) in enumerate(
        [(["s_app", "s_in", "s_straight", "n_out"], 6.0), (["w_in", "w_left", "s_out"], 10.0),
         (["e_in", "e_mid", "e_out"], 9.0)], start=1)]
    rng = np.random.default_rng(0)
    for car in cars:  # drifting across the lanes: samples at every distance from the paths
        car["y"] = car["y"] + np.cumsum(rng.normal(scale=0.4, size=car["y"].shape))
    tracks = track_table(cars)
    cut = track_assignments(scene.zones, tracks)
    assert cut == _uncut(monkeypatch, scene.zones, tracks)
    assert sum(map(len, cut)) > 50
