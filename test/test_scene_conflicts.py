from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scene_test_maps import merge_map, ring_map

from cpt_predictor.scene import ConflictError, Scene, SceneWarning, conflict_point, conflicts_from_yaml
from cpt_predictor.scene.conflicts import ConflictZone, zone_from_polylines
from cpt_predictor.scene.map_loading import load_lanelet_map
from cpt_predictor.scene.map_zones import conflicts_from_map
from cpt_predictor.scene.reference_path import ReferencePath

# ------------------------------------------------------------------ conflict point geometry


def test_crossing_lines():
    geo = conflict_point([[-10, 0], [10, 0]], [[0, -10], [0, 10]])
    assert geo.kind == "crossing"
    np.testing.assert_allclose(geo.point, [0, 0], atol=1e-12)
    assert geo.s_merging == pytest.approx(10.0)
    assert geo.s_circulating == pytest.approx(10.0)


def test_first_of_several_crossings_along_the_merging_line():
    # the circulating line is a U that the merging line crosses twice, at x = 2 and at x = 8
    u = [[2, -5], [2, 5], [8, 5], [8, -5]]
    geo = conflict_point([[0, 0], [10, 0]], u)
    np.testing.assert_allclose(geo.point, [2, 0], atol=1e-12)
    assert geo.s_merging == pytest.approx(2.0)
    assert geo.s_circulating == pytest.approx(5.0)


def test_merge_at_a_shared_junction_point():
    # ramp joins the main road at (0, 0) and then both follow the same line
    ramp = [[-20, -10], [0, 0], [20, 0]]
    main = [[-30, 0], [0, 0], [20, 0]]
    geo = conflict_point(ramp, main)
    assert geo.kind == "merge"
    np.testing.assert_allclose(geo.point, [0, 0], atol=1e-9)
    assert geo.s_merging == pytest.approx(math.hypot(20, 10))
    assert geo.s_circulating == pytest.approx(30.0)


def test_merge_without_touching_starts_where_the_lines_come_together():
    # the ramp ends up running 5 cm beside the main road from x = 0 on: never touches
    ramp = [[-20, -10], [0, -0.05], [20, -0.05]]
    main = [[-30, 0], [20, 0]]
    geo = conflict_point(ramp, main, merge_tolerance=0.1, merge_length=2.0)
    assert geo.kind == "merge"
    assert np.linalg.norm(geo.point - [0, -0.05]) < 0.3
    assert geo.s_circulating == pytest.approx(30.0, abs=0.3)
    # a stricter tolerance than the gap: they never meet
    assert conflict_point(ramp, main, merge_tolerance=0.01) is None


def test_shallow_approach_keeps_the_touch_point_unless_the_merge_is_long():
    main = [[-60, 0], [20, 0]]
    # at ~5.7 degrees the ramp is within 0.1 m for ~1 m (< merge_length) before it touches (0, 0): the touch
    geo = conflict_point([[-50, -5.0], [0, 0], [20, 0]], main, merge_tolerance=0.1, merge_length=2.0)
    np.testing.assert_allclose(geo.point, [0, 0], atol=1e-9)
    # at ~1.1 degrees it is within 0.1 m for 5 m (> merge_length): the merge starts 5 m before the touch
    geo = conflict_point([[-50, -1.0], [0, 0], [20, 0]], main, merge_tolerance=0.1, merge_length=2.0)
    assert geo.kind == "merge"
    np.testing.assert_allclose(geo.point, [-5.0, -0.1], atol=0.05)


def test_lines_that_never_meet():
    assert conflict_point([[0, 0], [10, 0]], [[0, 5], [10, 5]]) is None
    assert conflict_point([[0, 0], [10, 0]], [[11, -1], [11, 1]]) is None  # would meet only beyond the end


# ------------------------------------------------------------------ zones from polylines


def test_zone_from_polylines_zero_at_conflict_point():
    z = zone_from_polylines("x", [[-20, -10], [0, 0], [20, 0]], [[-30, 0], [20, 0]], stop_line_s=-3.0)
    assert isinstance(z.merging, ReferencePath)
    s, d = z.merging.frenet([[0, 0], [-10, -5]])
    assert s[0] == pytest.approx(0.0, abs=1e-9)
    assert s[1] == pytest.approx(-math.hypot(10, 5))
    s, d = z.circulating.frenet([[0, 0], [-10, 0], [5, 0]])
    np.testing.assert_allclose(s, [0, -10, 5], atol=1e-9)
    assert z.coverage()["circulating_before"] == pytest.approx(30.0)
    assert z.stop_line_s == -3.0
    assert z.path("merging") is z.merging


def test_zone_rejects_positive_stop_line_and_bad_point():
    m = ReferencePath([[0, 0], [1, 0]])
    with pytest.raises(ConflictError, match="stop_line_s must be a finite number <= 0"):
        ConflictZone("z", m, m, np.zeros(2), stop_line_s=1.0)
    with pytest.raises(ConflictError, match="point must be 2 finite numbers"):
        ConflictZone("z", m, m, np.zeros(3))
    with pytest.raises(ConflictError, match="never meet"):
        zone_from_polylines("z", [[0, 0], [10, 0]], [[0, 5], [10, 5]])


# ------------------------------------------------------------------ YAML


def write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "scene.yaml"
    f.write_text(text)
    return f


GOOD = """
zones:
  - id: ramp
    merging: {polyline: [[-20, -10], [0, 0], [20, 0]]}
    circulating: {polyline: [[-30, 0], [20, 0]]}
    stop_line_s: -4
  - id: cross
    merging: {polyline: [[-10, 0], [10, 0]]}
    circulating: {polyline: [[0, -10], [0, 10]]}
    conflict_point: [0.5, 0.0]
"""


def test_yaml_polylines(tmp_path):
    zones = conflicts_from_yaml(write(tmp_path, GOOD))
    assert [z.id for z in zones] == ["ramp", "cross"]
    np.testing.assert_allclose(zones[0].point, [0, 0], atol=1e-9)
    assert zones[0].stop_line_s == -4.0
    # explicit conflict point: its projection is s = 0 on both
    assert zones[1].merging.frenet([0.5, 0.0])[0] == pytest.approx(0.0)
    assert zones[1].circulating.frenet([0.0, 0.0])[0] == pytest.approx(0.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("zones: []", "'zones' must be a non-empty list"),
        ("something: 1", "expected a mapping with a 'zones' list"),
        ("zones: [{id: a, merging: {polyline: [[0, 0], [1, 0]]}}]", r"zones\[0\]: missing key 'circulating'"),
        ("zones: [{id: a, merging: {polyline: [[0, 0]]}, circulating: {polyline: [[0, 0], [1, 0]]}}]",
         r"zones\[0\]\.merging\.polyline must be a list of at least 2"),
        ("zones: [{id: a, merging: {polyline: [[0, 0], [1, 0]]}, circulating: {lanelets: [1, 2]}}]",
         r"zones\[0\]\.circulating\.lanelets needs a Lanelet2 map"),
        ("zones: [{id: a, merging: {path: [[0, 0], [1, 0]]}, circulating: {polyline: [[0, 0], [1, 0]]}}]",
         r"zones\[0\]\.merging must be a mapping with exactly one of 'lanelets' or 'polyline'"),
        ("zones: [{id: a, merging: {polyline: [[0, 0], [1, 0]]}, circulating: {polyline: [[0, 0], [1, 0]]}, "
         "stop_line_s: 2}]", r"zones\[0\]\.stop_line_s must be a number <= 0"),
        ("zones: [{id: a, merging: {polyline: [[0, 0], [1, 0]]}, circulating: {polyline: [[0, 0], [1, 0]]}, "
         "colour: red}]", r"zones\[0\]: unknown key\(s\) \['colour'\]"),
        ("zones: [{id: a, merging: {polyline: [[0, 0], [1, 0]]}, circulating: {polyline: [[0, 5], [1, 5]]}}]",
         r"zones\[0\]: zone 'a': the merging and circulating paths never meet"),
        ("zones: [{id: a, merging: {polyline: [[0, 0], [1, x]]}, circulating: {polyline: [[0, 0], [1, 0]]}}]",
         r"zones\[0\]\.merging\.polyline must be a list of \[x, y\]"),
    ],
)
def test_yaml_errors_name_the_key(tmp_path, text, message):
    with pytest.raises(ConflictError, match=message):
        conflicts_from_yaml(write(tmp_path, text))


def test_yaml_duplicate_id_bad_yaml_and_missing_file(tmp_path):
    dup = GOOD.replace("id: cross", "id: ramp")
    with pytest.raises(ConflictError, match=r"zones\[1\]\.id 'ramp' is used twice"):
        conflicts_from_yaml(write(tmp_path, dup))
    with pytest.raises(ConflictError, match="not valid YAML"):
        conflicts_from_yaml(write(tmp_path, "zones: [unclosed"))
    with pytest.raises(ConflictError, match="cannot read scene file"):
        conflicts_from_yaml(tmp_path / "missing.yaml")


def test_yaml_lanelet_sequences(tmp_path):
    f, ids, _ = merge_map(tmp_path / "merge.osm")
    lanelet_map = load_lanelet_map(f)
    text = (f"zones:\n  - id: ramp\n    merging: {{lanelets: [{ids['r0']}, {ids['r1']}, {ids['o1']}]}}\n"
            f"    circulating: {{lanelets: [{ids['m1']}, {ids['m2']}, {ids['o1']}]}}\n")
    (z,) = conflicts_from_yaml(write(tmp_path, text), lanelet_map)
    assert np.linalg.norm(z.point) < 1e-6
    assert z.merging.lanelet_ids == (ids["r0"], ids["r1"], ids["o1"])
    assert z.circulating.frenet([-10.0, 0.0])[0] == pytest.approx(-10.0, abs=0.05)
    bad = text.replace(f"{ids['m1']}, {ids['m2']}", f"{ids['m0']}, {ids['m2']}")
    msg = rf"zones\[0\]\.circulating\.lanelets: lanelet {ids['m2']} does not continue"
    with pytest.raises(ConflictError, match=msg):
        conflicts_from_yaml(write(tmp_path, bad), lanelet_map)
    with pytest.raises(ConflictError, match="no lanelet with id 999"):
        conflicts_from_yaml(write(tmp_path, text.replace(str(ids["r0"]), "999")), lanelet_map)


# ------------------------------------------------------------------ zones from a map


def test_merge_map_zone(tmp_path):
    f, ids, rule = merge_map(tmp_path / "merge.osm")
    scene = Scene.from_map(f)
    (z,) = scene.zones
    assert z.id == f"rule_{rule}" and z.rule_id == rule
    np.testing.assert_allclose(z.point, [0, 0], atol=1e-6)
    # a merge away from a ring is a junction zone (scene.junction_zones): whole routes through the rule's
    # lanelets, at least the coverage asked for around the conflict point
    cov = z.coverage()
    assert cov["merging_before"] >= 40.0 and cov["circulating_before"] >= 60.0
    assert cov["merging_after"] >= 20.0 and cov["circulating_after"] >= 20.0
    assert z.merging.lanelet_ids == (ids["r0"], ids["r1"], ids["o1"], ids["o2"])
    assert z.circulating.lanelet_ids == (ids["m0"], ids["m1"], ids["m2"], ids["o1"], ids["o2"])
    # straight main road: s is x, negative before the merge; the ramp arrives from the right (d < 0 side)
    s, d = z.circulating.frenet([[-35.0, 0.0], [10.0, 1.0]])
    np.testing.assert_allclose(s, [-35.0, 10.0], atol=1e-6)
    assert d[1] == pytest.approx(1.0, abs=1e-6)
    # the stop line crosses the ramp near x = -5 (y = -2.5): about 5.59 m before the merge (the lanelet's
    # centerline bends a little as its end section is square to the main road; smoothing shortens the kink)
    assert z.stop_line_s == pytest.approx(-math.hypot(5.0, 2.5), abs=0.1)
    (raw,) = conflicts_from_map(load_lanelet_map(f), smoothing=0.0)
    assert raw.stop_line_s == pytest.approx(-math.hypot(5.0, 2.5), abs=0.03)


def test_ring_map_follows_the_ring_not_the_entries(tmp_path):
    f, ids, rules = ring_map(tmp_path / "ring.osm", radius=20.0)
    scene = Scene.from_map(f)
    assert len(scene.zones) == 2
    by_rule = {z.rule_id: z for z in scene.zones}
    z0, z3 = by_rule[rules["e0"]], by_rule[rules["e3"]]
    np.testing.assert_allclose(z0.point, [20.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(z3.point, [-20.0, 0.0], atol=1e-6)
    ring = {ids[f"ring{k}"] for k in range(6)}
    for z in (z0, z3):
        # backwards through node 3 / node 0 the circulating path stays on the ring (not the other entry),
        # forwards through node 1 it stays on the ring (not the exit)
        assert set(z.circulating.lanelet_ids) <= ring
        assert z.coverage()["circulating_before"] == pytest.approx(60.0)
        # on the ring (centre 0, radius 20, ccw) s grows with the polar angle; the conflict point is s = 0
        th = np.arctan2(z.point[1], z.point[0]) + np.array([-1.0, -0.5, 0.5])
        s, d = z.circulating.frenet(np.c_[20 * np.cos(th), 20 * np.sin(th)])
        np.testing.assert_allclose(s, 20 * np.array([-1.0, -0.5, 0.5]), atol=1.0)
        assert np.all(np.abs(d) < 0.6)  # smoothing shrinks the polygonal ring a little
    assert ids["a0"] in z0.merging.lanelet_ids and ids["e0"] in z0.merging.lanelet_ids
    # e3 has no predecessor: the merging path is extended straight to 40 m before the conflict point
    assert z3.merging.lanelet_ids[0] == ids["e3"]
    assert z3.coverage()["merging_before"] == pytest.approx(40.0)
    e3_start = np.array([-32.0, 22.0])
    assert z3.merging.frenet(e3_start)[0] == pytest.approx(-np.linalg.norm(e3_start - [-20, 0]), abs=0.3)
    assert z0.stop_line_s is None


def test_rule_whose_paths_never_meet_is_skipped_with_a_warning(tmp_path):
    f, ids, _ = merge_map(tmp_path / "merge.osm")
    lanelet_map = load_lanelet_map(f)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        zones = conflicts_from_map(lanelet_map, search_ahead=0.0, before_circulating=5.0)
    # with no successors searched, r1 still meets m2 at their common end point
    assert len(zones) == 1 and not caught
    # a map whose rule pairs the ramp with a lanelet far downstream that it never reaches backwards
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from cpt_predictor.scene.lanelet_paths import LaneletTopology
        from cpt_predictor.scene.map_zones import _pair_zone

        topo = LaneletTopology(lanelet_map)
        ll = lanelet_map.laneletLayer
        zone = _pair_zone(topo, "z", 1, ll.get(ids["r0"]), ll.get(ids["m0"]), None, before_merging=10.0,
                          before_circulating=10.0, after=5.0, search_ahead=5.0, merge_tolerance=0.1,
                          merge_length=2.0, extend=True, smoothing=0.0, min_radius=0.0)
    assert zone is None
    assert any(issubclass(w.category, SceneWarning) and "never meet" in str(w.message) for w in caught)
