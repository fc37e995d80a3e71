"""Conflict zones checked with synthetic vehicles along every lanelet route (cpt_predictor.data.map_check).

Small synthetic maps for the fixes (a ring shorter than the circulating paths, a yield lanelet that fans
out, a kinked stub at a map's edge), and every roundabout map of the INTERACTION data (skipped where
../shared/data is absent).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from scene_test_maps import fan_map, ring_map

from cpt_predictor.data.map_check import check_map, drive, expected_routes, lanelet_routes, ring_entries, route_xy
from cpt_predictor.scene import Scene
from cpt_predictor.scene.lanelet_paths import LaneletTopology
from cpt_predictor.scene.map_zones import self_overlap_cut
from cpt_predictor.scene.polylines import extended_straight, start_direction

MAPS = Path(__file__).resolve().parents[2] / "shared" / "data" / "interaction" / "maps"


def _stop_line_notes_only(problems: list[str]) -> list[str]:
    return [p for p in problems if "stop line" not in p]


# ------------------------------------------------------------------ a ring shorter than the paths
def test_small_ring_circulating_paths_keep_to_the_ring_and_off_themselves(tmp_path):
    # radius 9: 56 m round, less than the 60 m + 20 m of a circulating path; before the fix the path ran
    # round the ring and back out along the zone's own entry (merging == circulating before the CP)
    f, ids, rules = ring_map(tmp_path / "ring.osm", radius=9.0)
    scene = Scene.from_map(f)
    topo = LaneletTopology(scene.lanelet_map)
    ring = {ids[f"ring{k}"] for k in range(6)}
    for z in scene.zones:
        assert set(z.circulating.lanelet_ids) <= ring
        assert ids["e0"] not in z.circulating.lanelet_ids and ids["e3"] not in z.circulating.lanelet_ids
        # the part past the conflict point follows the ring (not the exit x1, not a straight line)
        for s in (5.0, 10.0, 19.0):
            assert np.linalg.norm(z.circulating.point_at(s)) == pytest.approx(9.0, abs=2.0)  # smoothed inwards
        # ... and the part before it keeps clear of it
        xy, s = z.circulating.xy, z.circulating.arclength - z.circulating.s_origin
        sep = s[None, :] - s[:, None]
        dist = np.linalg.norm(xy[:, None] - xy[None], axis=2)
        before, past = s < 0.0, s > 0.0
        assert not np.any((dist < 7.9) & (sep > 24.0) & before[:, None] & past[None, :])
        assert 10.0 < z.coverage()["circulating_before"] < 60.0
    rep = check_map(scene.lanelet_map, scene.zones)
    assert _stop_line_notes_only(rep.problems) == []
    # a vehicle from e3 round the ring to node 0 is an interacting vehicle at e0's zone
    z0 = next(z for z in scene.zones if z.rule_id == rules["e0"])
    k = next(k for k, r in enumerate(rep.routes) if r[0] == ids["e3"] and ids["ring5"] in r and ids["ring0"] in r)
    assert any(h.route == k and h.zone_id == z0.id and h.role == "circulating" for h in rep.hits)
    assert k in expected_routes(topo, z0, "circulating", rep.routes)


def test_self_overlap_cut_on_a_circle():
    th = np.linspace(0.0, 8.0, 801)  # 80 m of a circle of radius 10 m (62.8 m round)
    xy = 10.0 * np.c_[np.cos(th), np.sin(th)]
    cut = self_overlap_cut(xy, 60.0, clearance=8.0)
    # the part past the CP (arc 60..80) comes round to arc 60 + 20 - 62.8 = 17.2 m from the start: cut so that
    # what is left keeps 8 m (chord) away from it
    arclen = 10.0 * th
    kept = xy[arclen >= cut]
    late = xy[arclen > 60.0]
    d = np.linalg.norm(kept[arclen[arclen >= cut] < 60.0 - 24.0][:, None] - late[None], axis=2)
    assert 17.0 < cut < 35.0 and d.min() >= 7.5
    assert self_overlap_cut(np.c_[np.linspace(0, 80, 81), np.zeros(81)], 60.0) == 0.0


# ------------------------------------------------------------------ a yield lanelet that fans out
def test_fan_out_branch_gets_its_own_zone(tmp_path):
    f, ids, rule = fan_map(tmp_path / "fan.osm")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        scene = Scene.from_map(f)
    # away from a ring every route of the yield lanelet is paired with the main road's (scene.junction_zones)
    assert [z.id for z in scene.zones] == [f"rule_{rule}_{ids['y']}_{ids['m2']}_{k}" for k in (0, 1)]
    main, extra = scene.zones
    np.testing.assert_allclose(main.point, [0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(extra.point, [15.0, 0.0], atol=1e-6)
    assert ids["a"] in main.merging.lanelet_ids and ids["b"] in extra.merging.lanelet_ids
    assert extra.stop_line_s is not None and extra.stop_line_s < main.stop_line_s < 0
    rep = check_map(scene.lanelet_map, scene.zones)
    assert _stop_line_notes_only(rep.problems) == []
    via_b = next(k for k, r in enumerate(rep.routes) if ids["b"] in r)
    assert [(h.zone_id, h.role) for h in rep.hits_of(via_b)] == [(extra.id, "merging")]
    assert rep.hits_of(via_b)[0].s_start <= -39.0


# ------------------------------------------------------------------ the straight extension at a map's edge
def test_start_direction_ignores_a_kinked_first_segment():
    straight = np.array([[0.0, 0.0], [1.0, 0.2], [10.0, 2.0]])
    u = start_direction(straight)
    np.testing.assert_array_equal(u, (straight[1] - straight[0]) / np.linalg.norm(straight[1] - straight[0]))
    stub = np.array([[0.0, 0.0], [0.6, 0.5], [1.0, 0.2], [2.0, 0.1], [3.0, 0.1], [10.0, 0.0]])  # 40 deg kink
    u = start_direction(stub)
    assert abs(np.degrees(np.arctan2(u[1], u[0]))) < 5.0
    xy, s_cp = extended_straight(stub, 5.0, 30.0, 0.0)
    assert s_cp == pytest.approx(30.0)
    assert abs(xy[0, 1]) < 2.5 and xy[0, 0] == pytest.approx(-25.0, abs=0.5)


# ------------------------------------------------------------------ the synthetic drive itself
def test_drive_samples_at_constant_speed():
    t, xy, h = drive(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]), speed=5.0, dt_ms=100)
    assert np.all(np.diff(t) == 100)
    np.testing.assert_allclose(np.linalg.norm(np.diff(xy, axis=0), axis=1), 0.5, atol=1e-9)
    assert h[0] == 0.0 and h[-1] == pytest.approx(np.pi / 2)


# ------------------------------------------------------------------ the INTERACTION roundabouts
ROUNDABOUTS = {
    # map: number of zones
    "DR_USA_Roundabout_FT": 7,
    "DR_CHN_Roundabout_LN": 18,
    "DR_USA_Roundabout_EP": 7,
    "DR_USA_Roundabout_SR": 4,
}
#: EP's west entry is a 2.7 m stub lanelet at the map's edge: 8.8 m of map before its conflict point.
ALLOWED = {"DR_USA_Roundabout_EP": ["zone rule_50002: the map covers only 8.8 m of the merging path before the "
                                    "conflict point"]}


@pytest.fixture(scope="module", params=sorted(ROUNDABOUTS))
def roundabout(request):
    path = MAPS / f"{request.param}.osm"
    if not path.exists():
        pytest.skip(f"{path} is absent (the INTERACTION maps are expected in ../shared/data/interaction/maps)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = Scene.from_map(path)
    return request.param, scene


def test_every_entry_and_every_route_is_assigned_as_expected(roundabout):
    name, scene = roundabout
    import lanelet2

    assert len(scene.zones) == ROUNDABOUTS[name]
    # every yield lanelet of every RightOfWay rule gets a zone (all maps: each rule has yield lanelets)
    yields = {ll.id for r in scene.lanelet_map.regulatoryElementLayer if isinstance(r, lanelet2.core.RightOfWay)
              for ll in r.yieldLanelets()}
    assert yields <= {i for z in scene.zones for i in z.merging.lanelet_ids}
    # synthetic vehicles along every route, starting 30 m before the map (checks the straight extensions too)
    rep = check_map(scene.lanelet_map, scene.zones, source=name, lead_in=30.0)
    assert rep.problems == ALLOWED.get(name, [])
    # every entry into the ring has routes, and every route through an entry is a target somewhere
    topo = LaneletTopology(scene.lanelet_map)
    assert ring_entries(topo) == rep.entries and rep.entries
    for e in rep.entries:
        ks = rep.routes_through(e)
        assert ks and all(rep.hits_of(k, "merging") for k in ks)
    # every zone has targets from 20 m or more and interacting vehicles from 35 m or more before its CP
    for z in scene.zones:
        m = [h.s_start for h in rep.hits if h.zone_id == z.id and h.role == "merging"]
        c = [h.s_start for h in rep.hits if h.zone_id == z.id and h.role == "circulating"]
        assert m and min(m) <= -20.0, (z.id, m)
        assert c and min(c) <= -35.0, (z.id, c)


def test_routes_without_lead_in_reach_every_zone_the_map_allows(roundabout):
    name, scene = roundabout
    rep = check_map(scene.lanelet_map, scene.zones, source=name)
    allowed = ALLOWED.get(name, []) + ([
        "ring entry lanelet 30031: route 43 (30056, 30031, 30000, 30022, 30043) approaches no zone as target",
        "zone rule_50002: no route approaches its merging path",
    ] if name == "DR_USA_Roundabout_EP" else [])
    assert sorted(rep.problems) == sorted(allowed)
    topo = LaneletTopology(scene.lanelet_map)
    assert rep.routes == lanelet_routes(topo)
    assert all(len(route_xy(topo, r)) >= 2 for r in rep.routes)


# ------------------------------------------------------------------ the INTERACTION intersections
INTERSECTIONS = {
    # map: number of zones (scene.junction_zones: every pair of routes through a rule's lanelets that meets)
    "DR_USA_Intersection_GL": 78,
    "DR_USA_Intersection_EP0": 23,
    "DR_USA_Intersection_EP1": 12,
    "DR_USA_Intersection_MA": 8,
}


@pytest.mark.parametrize("name", sorted(INTERSECTIONS))
def test_intersection_zones_cover_every_yield_lanelet_with_stop_lines(name):
    path = MAPS / f"{name}.osm"
    if not path.exists():
        pytest.skip(f"{path} is absent (the INTERACTION maps are expected in ../shared/data/interaction/maps)")
    import lanelet2

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = Scene.from_map(path)
    assert len(scene.zones) == INTERSECTIONS[name]
    yields = {ll.id for r in scene.lanelet_map.regulatoryElementLayer if isinstance(r, lanelet2.core.RightOfWay)
              for ll in r.yieldLanelets()}
    assert yields <= {i for z in scene.zones for i in z.merging.lanelet_ids}
    # synthetic vehicles along every route, starting 30 m before the map
    rep = check_map(scene.lanelet_map, scene.zones, source=name, lead_in=30.0)
    assert set(rep.junction_yields) == yields
    # every zone has its stop line (GL's rule 50004 has none of its own: the map's stop line across the lane)
    # and is approached as target and as interacting vehicle from well before its conflict point
    kinds = ("no stop line", "stop line", "no route approaches", "degenerate", "the map covers only")
    assert [m for m in rep.problems if any(k in m for k in kinds)] == []
    for z in scene.zones:
        m = [h.s_start for h in rep.hits if h.zone_id == z.id and h.role == "merging"]
        c = [h.s_start for h in rep.hits if h.zone_id == z.id and h.role == "circulating"]
        assert m and min(m) <= -20.0, (z.id, m)
        assert c and min(c) <= -35.0, (z.id, c)
