"""The synthetic Lanelet2 maps: OSM round trip, RightOfWay rules, routing, and the scene built from them."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("lanelet2")

import lanelet2
from lanelet2.io import Origin
from lanelet2.projection import UtmProjector

from cpt_predictor.simulate.map_builder import load_map, routing_graph, write_map
from cpt_predictor.simulate.merge_map import build_merge_map
from cpt_predictor.simulate.roundabout_map import build_roundabout_map


@pytest.fixture(scope="module")
def roundabout():
    return build_roundabout_map()


@pytest.fixture(scope="module")
def roundabout_file(roundabout, tmp_path_factory):
    path = tmp_path_factory.mktemp("rb") / "map.osm"
    write_map(roundabout, path)
    return path


@pytest.fixture(scope="module")
def merge_file(tmp_path_factory):
    smap = build_merge_map()
    path = tmp_path_factory.mktemp("mg") / "map.osm"
    write_map(smap, path)
    return smap, path


def _load(path):
    # exactly how the INTERACTION maps are loaded
    return lanelet2.io.load(str(path), UtmProjector(Origin(0.0, 0.0)))


def test_roundabout_round_trip_keeps_metric_coordinates(roundabout, roundabout_file):
    loaded = _load(roundabout_file)
    assert len(loaded.laneletLayer) == len(roundabout.lanelet_map.laneletLayer) == 8 + 4 * 4
    orig = {p.id: (p.x, p.y) for p in roundabout.lanelet_map.pointLayer}
    back = {p.id: (p.x, p.y) for p in loaded.pointLayer}
    assert set(back) == set(orig)
    err = max(math.hypot(back[i][0] - orig[i][0], back[i][1] - orig[i][1]) for i in orig)
    assert err < 1e-4, f"round trip moved a point by {err} m"
    # the ring points really are on the ring
    radii = sorted(
        {
            round(math.hypot(*orig[p.id]), 3)
            for ll in roundabout.lanelet_map.laneletLayer
            if ll.id in roundabout.priority_lanelets
            for p in ll.leftBound
        }
    )
    assert radii == [23.0]


def test_roundabout_lanelets_carry_interaction_attributes(roundabout_file):
    loaded = _load(roundabout_file)
    for ll in loaded.laneletLayer:
        attrs = dict(ll.attributes)
        assert attrs["type"] == "lanelet" and attrs["subtype"] == "road"
        assert attrs["location"] == "urban" and attrs["one_way"] == "yes"
        assert ll.leftBound.attributes["type"] and ll.rightBound.attributes["type"]
    assert min(p.id for p in loaded.pointLayer) >= 1000
    assert min(ll.id for ll in loaded.laneletLayer) >= 30000


def test_roundabout_has_one_right_of_way_rule_per_entry(roundabout, roundabout_file):
    loaded = _load(roundabout_file)
    graph = routing_graph(loaded)
    rules = [re for re in loaded.regulatoryElementLayer if re.attributes["subtype"] == "right_of_way"]
    assert len(rules) == 4 == len(roundabout.zones)
    by_id = {z.regulatory_element_id: z for z in roundabout.zones}
    for re in rules:
        zone = by_id[re.id]
        (yl,) = re.yieldLanelets()
        (row,) = re.rightOfWayLanelets()
        assert yl.id == zone.yield_lanelet_id and row.id == zone.right_of_way_lanelet_id
        assert row.id in roundabout.priority_lanelets and yl.id not in roundabout.priority_lanelets
        assert re.stopLine.id == zone.stop_line_id and re.stopLine.attributes["type"] == "stop_line"
        # the entry and the ring lanelet it merges with end on the same cross section
        assert [ll.id for ll in graph.following(yl)] == [zone.merge_lanelet_id]
        assert [ll.id for ll in graph.following(row)] == [zone.merge_lanelet_id]
        # the conflict point is where both centerlines end, on the ring
        end_y, end_r = yl.centerline[-1], row.centerline[-1]
        assert math.hypot(end_y.x - end_r.x, end_y.y - end_r.y) < 1e-3
        assert math.hypot(end_y.x - zone.conflict_point[0], end_y.y - zone.conflict_point[1]) < 1e-3
        assert math.hypot(*zone.conflict_point) == pytest.approx(25.0, abs=1e-6)
        # the stop line crosses the entry a few metres before the conflict point
        mid = np.mean([(p.x, p.y) for p in re.stopLine], axis=0)
        center = np.array([(p.x, p.y) for p in yl.centerline])
        assert np.min(np.linalg.norm(center - mid, axis=1)) < 0.6
        assert -12.0 < zone.stop_line_s < -4.0
        assert -12.0 < zone.priority_clear_s < -4.0


def test_roundabout_routes_go_entry_ring_exit(roundabout, roundabout_file):
    loaded = _load(roundabout_file)
    graph = routing_graph(loaded)
    entries = {z.yield_lanelet_id for z in roundabout.zones}
    n_routes = 0
    for src in roundabout.sources:
        assert len(roundabout.routes[src]) == 3  # every other arm, no U-turn
        for sink in roundabout.routes[src]:
            path = graph.shortestPath(loaded.laneletLayer[src], loaded.laneletLayer[sink])
            assert path is not None, f"no route {src} -> {sink}"
            ids = [ll.id for ll in path]
            assert ids[0] == src and ids[-1] == sink
            assert ids[1] in entries
            ring = ids[2:-2]
            assert ring and all(i in roundabout.priority_lanelets for i in ring)
            assert ids[-2] not in roundabout.priority_lanelets
            n_routes += 1
    assert n_routes == 12
    # a U-turn would have to go round the whole ring: the ring is a closed one-way loop
    ring_ids = sorted(roundabout.priority_lanelets)
    for i in ring_ids:
        nxt = [ll.id for ll in graph.following(loaded.laneletLayer[i]) if ll.id in roundabout.priority_lanelets]
        assert len(nxt) == 1


def test_three_arm_roundabout_and_bad_parameters():
    smap = build_roundabout_map(n_arms=3)
    assert len(smap.zones) == 3 and len(smap.lanelet_map.laneletLayer) == 6 + 3 * 4
    with pytest.raises(ValueError, match="n_arms"):
        build_roundabout_map(n_arms=5)
    with pytest.raises(ValueError, match="join_angle_deg"):
        build_roundabout_map(join_angle_deg=60)
    with pytest.raises(ValueError, match="arm_inner_radius"):
        build_roundabout_map(arm_inner_radius=20)


def test_merge_map_round_trip_and_rule(merge_file):
    smap, path = merge_file
    loaded = _load(path)
    assert len(loaded.laneletLayer) == 6
    (re,) = [r for r in loaded.regulatoryElementLayer if r.attributes["subtype"] == "right_of_way"]
    zone = smap.zones[0]
    assert re.yieldLanelets()[0].id == zone.yield_lanelet_id
    assert re.rightOfWayLanelets()[0].id == zone.right_of_way_lanelet_id
    graph = routing_graph(loaded)
    for src in smap.sources:
        ids = [ll.id for ll in graph.shortestPath(loaded.laneletLayer[src], loaded.laneletLayer[smap.sinks[0]])]
        assert zone.merge_lanelet_id in ids
    assert zone.conflict_point == (0.0, 0.0)
    # the ramp meets the main road at 15 degrees: one lane width (4 m) apart 4 / sin 15 deg before the merge
    assert zone.stop_line_s == pytest.approx(-4.0 / math.sin(math.radians(15.0)), abs=0.1)


def test_load_map_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.osm"):
        load_map(tmp_path / "nothere.osm")


def test_scene_finds_one_zone_per_entry(roundabout, roundabout_file):
    scene_mod = pytest.importorskip("cpt_predictor.scene")
    scene = scene_mod.Scene.from_map(roundabout_file)
    assert len(scene) == 4
    by_rule = {z.regulatory_element_id: z for z in roundabout.zones}
    for zone in scene:
        spec = by_rule[zone.rule_id]
        assert np.hypot(*(np.asarray(zone.point) - spec.conflict_point)) < 0.05
        assert zone.stop_line_s == pytest.approx(spec.stop_line_s, abs=0.3)
        assert spec.yield_lanelet_id in zone.merging.lanelet_ids
        assert spec.right_of_way_lanelet_id in zone.circulating.lanelet_ids
