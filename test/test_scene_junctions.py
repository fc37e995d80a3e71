"""Junction zones (scene.junction_zones): every pair of routes through a rule's lanelets that meets.

On the synthetic four-way junction of ``scene_test_maps.junction_map`` (the side road from the south
yields to both directions of the main road, whose westbound lane may turn left across it).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from scene_test_maps import drive_route, junction_map, track_table

from cpt_predictor.data import CaseParams, extract_cases, zone_path_tracks, zones_path_tracks
from cpt_predictor.online.predictor import ObjectState
from cpt_predictor.online.scene_predictor import predictor_for_zones, shared_paths
from cpt_predictor.scene import Scene
from cpt_predictor.scene.assignment import AssignmentParams, path_params


@pytest.fixture(scope="module")
def junction(tmp_path_factory):
    f, ids, rule = junction_map(tmp_path_factory.mktemp("junction") / "junction.osm")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = Scene.from_map(f)
    return scene, ids, rule


def names(ids, lanelet_ids):
    by_id = {v: k for k, v in ids.items()}
    return tuple(by_id[i] for i in lanelet_ids)


def test_every_route_pair_that_meets_is_a_zone(junction):
    scene, ids, rule = junction
    found = {(names(ids, z.merging.lanelet_ids)[2], names(ids, z.circulating.lanelet_ids)[1]): z for z in scene.zones}
    # the side road's three routes against the main road's: crossings and two merges; the right turn meets
    # nothing westbound, the eastbound right turn into the south leg meets nothing of the side road's
    expected = {("s_straight", "w_mid"): (1.75, 1.75), ("s_straight", "w_left"): (1.75, 0.0),
                ("s_left", "w_mid"): (-7.0, 1.75), ("s_left", "w_left"): (0.0, -1.75),
                ("s_straight", "e_mid"): (1.75, -1.75), ("s_left", "e_mid"): (0.0, -1.75),
                ("s_right", "e_mid"): (7.0, -1.75)}
    assert set(found) == set(expected)
    for key, point in expected.items():
        np.testing.assert_allclose(found[key].point, point, atol=0.05, err_msg=str(key))
        assert found[key].rule_id == rule
    # the stop line is the map's stop_line line string across s_in at y = -8 (the rule has none)
    for key, z in found.items():
        turn = {"s_straight": found[key].point[1] + 8.0, "s_right": None, "s_left": None}[key[0]]
        if turn is not None:
            assert z.stop_line_s == pytest.approx(-turn, abs=0.1)
        assert -20.0 < z.stop_line_s < 0
    w, e = ids["w_in"], ids["e_in"]
    assert sorted(z.id for z in scene.zones) == sorted([f"rule_{rule}_{ids['s_in']}_{w}_{k}" for k in range(4)]
                                                       + [f"rule_{rule}_{ids['s_in']}_{e}_{k}" for k in range(3)])


def test_zones_of_a_route_share_its_polyline_and_tracker(junction):
    scene, ids, _ = junction
    groups = shared_paths(scene.zones)
    # three merging routes, two westbound and one eastbound circulating route: 14 paths, 6 trackers
    assert len(groups) == 6
    for g in groups:
        for key, offset in g.members.items():
            zone_id, role = key.split("/")
            path = scene.zone(zone_id).path(role)
            np.testing.assert_array_equal(path.xy, g.path.xy)
            assert path.s_origin - g.path.s_origin == pytest.approx(offset)
    # the merging paths cover their approach well before the conflict point, both ends on the map or extended
    for z in scene.zones:
        cov = z.coverage()
        assert cov["merging_before"] >= 40.0 and cov["circulating_before"] >= 60.0
        assert cov["merging_after"] >= 20.0 and cov["circulating_after"] >= 20.0


def test_a_wide_yield_lanelet_widens_the_assignment(junction):
    scene, ids, _ = junction
    z = scene.zones[0]
    # s_in is 5.25 m wide along y in [-23, -14]: a car waiting on its left side, 2.1 m off the centerline
    assert z.merging.half_width == pytest.approx(2.625, abs=0.05)
    p = path_params(z.merging, AssignmentParams())
    assert p.lateral_tol == pytest.approx(z.merging.half_width)
    s, d, _ = z.merging.project(np.array([[-1.25, -18.5]]))
    assert 1.75 < abs(d[0]) < p.lateral_tol
    enter, _, _, _ = __import__("cpt_predictor.scene.assignment", fromlist=["x"]).assignment_conditions(
        z.merging, np.array([[-1.25, -18.5]]), np.array([math.pi / 2]), AssignmentParams())
    assert enter[0]


def crossing_traffic(scene, ids):
    # T (1) goes straight north at 6 m/s and reaches y = 0 after 10 s; I (2) comes west at 10 m/s and turns
    # left across it into the south leg, at (1.75, 0) after ~7.9 s: T yields to a turning priority car
    return track_table([drive_route(scene.lanelet_map, ids, ["s_app", "s_in", "s_straight", "n_out"], 6.0, 0, 150, 1),
                        drive_route(scene.lanelet_map, ids, ["w_in", "w_left", "s_out"], 10.0, 0, 150, 2)])


def test_a_turning_priority_car_is_one_pair_at_the_conflict_nearest_the_target(junction):
    scene, ids, _ = junction
    tracks = crossing_traffic(scene, ids)
    predictor = predictor_for_zones(scene.zones)
    zones = {z.id: z for z in scene.zones}
    seen = 0
    for t in np.unique(tracks.timestamp_ms):
        rows = np.flatnonzero(tracks.timestamp_ms == t)
        states = [ObjectState(str(tracks.track_id[r]), int(t), float(tracks.x[r]), float(tracks.y[r]),
                              float(tracks.psi_rad[r]), float(np.hypot(tracks.vx[r], tracks.vy[r]))) for r in rows]
        res = predictor.step(int(t), states)
        pairs = [(k.target_id, k.interacting_id) for k in res.keys]
        assert len(pairs) == len(set(pairs)), "one pair per target and interacting vehicle"
        for k, s_T in zip(res.keys, [] if res.windows is None else res.windows.s_T[:, -1], strict=True):
            assert (k.target_id, k.interacting_id) == ("1", "2")
            z = zones[k.zone_id]
            assert ids["w_in"] in z.circulating.lanelet_ids
            # the kept zone is the one whose conflict point T is nearest to among those both are on now
            tT, tI = predictor.tracks["1"], predictor.tracks["2"]
            on_both = [zp.zone_id for zp in predictor.zones
                       if zp.merging_key in tT.s and zp.circulating_key in tI.s
                       and -40 <= tT.s[zp.merging_key][-1] - zp.merging_offset < 0
                       and -60 <= tI.s[zp.circulating_key][-1] - zp.circulating_offset < 0]
            nearest = max(on_both, key=lambda zid: zones[zid].merging.frenet(np.array([tT.xy[-1]]))[0][0])
            assert zones[nearest].merging.frenet(np.array([tT.xy[-1]]))[0][0] == pytest.approx(s_T, abs=1e-6)
            seen += 1
            if 7400 < t < 7800:  # I has turned off the main road and not yet crossed T's path
                assert ids["w_left"] in z.circulating.lanelet_ids
    assert seen > 30


def test_cases_at_a_junction_label_the_conflict_both_reach(junction):
    scene, ids, _ = junction
    tracks = crossing_traffic(scene, ids)
    cases = extract_cases(scene, tracks, "crossing.csv", CaseParams())
    assert len(cases) == 1
    (c,) = cases
    assert (c.target_id, c.interacting_id, c.label_pass) == (1, 2, False)
    z = scene.zone(c.zone_id)
    assert ids["w_left"] in z.circulating.lanelet_ids and ids["s_straight"] in z.merging.lanelet_ids
    np.testing.assert_allclose(z.point, (1.75, 0.0), atol=0.05)
    assert c.t_arrive_I_ms == pytest.approx(7860, abs=60) and c.t_arrive_T_ms == pytest.approx(10000, abs=60)
    # the shared assignment equals each zone's own
    shared = zones_path_tracks(scene.zones, tracks)
    for z in scene.zones:
        own = zone_path_tracks(z, tracks)
        for a, b in zip(own, shared[z.id], strict=True):
            assert [p.track_id for p in a] == [p.track_id for p in b]
            for pa, pb in zip(a, b, strict=True):
                np.testing.assert_array_equal(pa.on, pb.on)
                np.testing.assert_allclose(pa.s, pb.s, atol=1e-9)


def test_conflict_labels_from_the_map_alone(junction):
    from cpt_predictor.data.conflict_labels import conflict_labels

    scene, ids, rule = junction
    tracks = crossing_traffic(scene, ids)
    # a third car drives east and turns right into the south leg 40 s later: it meets nobody
    lone = drive_route(scene.lanelet_map, ids, ["e_in", "e_right", "s_out"], 10.0, 40000, 100, 3)
    cols = {k: np.concatenate([tracks_col, lone[k]]) for k, tracks_col in
            (("track_id", tracks.track_id), ("frame_id", tracks.frame_id), ("timestamp_ms", tracks.timestamp_ms),
             ("x", tracks.x), ("y", tracks.y), ("vx", tracks.vx), ("vy", tracks.vy), ("psi_rad", tracks.psi_rad))}
    lab = conflict_labels(scene.lanelet_map, track_table([cols]), "crossing.csv")
    assert lab.n_pairs == 1
    assert set(lab.target_id) == {1} and set(lab.interacting_id) == {2} and not lab.label_pass.any()
    assert set(lab.rule_id) == {rule} and set(lab.kind) == {"crossing"}
    # frames: every sample from the first full window of both (0.9 s) to the first passage (I at ~7.86 s)
    assert lab.t_ms.min() == 900 and 7700 <= lab.t_ms.max() < 7860
    np.testing.assert_allclose(lab.time_to_first_s, (7860 - lab.t_ms) / 1000.0, atol=0.06)
    # distances along the routes (on the route's 0.5 m samples): T starts 60 m before the crossing at (1.75, 0)
    np.testing.assert_allclose(lab.dist_target_m, 60.0 - 6.0 * lab.t_ms / 1000.0, atol=0.6)  # 0.5 m samples


def test_the_map_kind_picks_the_shipped_model(junction, tmp_path):
    from scene_test_maps import ring_map

    from cpt_predictor.model.model_file import default_model_path, load_model
    from cpt_predictor.ros.parameters import model_path
    from cpt_predictor.scene.junction_zones import map_kind

    scene, _, _ = junction
    assert scene.kind == "junction" and {z.kind for z in scene.zones} == {"junction"}
    assert map_kind(scene.lanelet_map) == "junction"
    ring = Scene.from_map(ring_map(tmp_path / "ring.osm")[0])
    assert ring.kind == "roundabout" and map_kind(ring.lanelet_map) == "roundabout"
    assert default_model_path("junction").name == "cpt_params_junction.yaml"
    assert default_model_path(ring.kind) == default_model_path() and default_model_path("mixed") == default_model_path()
    assert load_model(default_model_path("junction")).kind == load_model(default_model_path()).kind
    assert model_path("", scene.kind) == str(default_model_path("junction"))
    assert model_path("x.yaml", "junction") == "x.yaml"
    with pytest.raises(ValueError, match="kind must be one of"):
        replace(scene.zones[0], kind="ring")


def test_predict_without_a_model_takes_the_junction_preset(junction, tmp_path):
    import argparse

    from cpt_predictor.commands.predict import _map_kind

    scene, _, _ = junction
    assert _map_kind(argparse.Namespace(paths=None, map=scene.source)) == "junction"


def test_the_model_holds_a_yielding_target_at_the_conflict_lane_not_the_stop_line(junction):
    from cpt_predictor.online.scene_predictor import zone_paths

    scene, ids, _ = junction
    # the map's stop line is found (check_map, plots) but a junction's yielding target waits at the
    # edge of the conflicting lane: the cases and the predictor give the model no stop line there
    assert all(z.stop_line_s is not None and z.yield_line_s is None for z in scene.zones)
    assert all(np.isnan(zp.stop_line_s) for zp in zone_paths(scene.zones))
    (c,) = extract_cases(scene, crossing_traffic(scene, ids), "crossing.csv", CaseParams())
    assert np.isnan(c.stop_line_s)
