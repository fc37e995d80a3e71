"""Scene geometry on the real INTERACTION maps (skipped when the licensed data is not present)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from cpt_predictor.scene import Scene, SceneWarning
from cpt_predictor.scene.assignment import AssignmentParams, assign_along_track
from cpt_predictor.scene.lanelet_paths import LaneletTopology, centerline_xy
from cpt_predictor.scene.map_loading import load_lanelet_map
from cpt_predictor.scene.map_zones import conflicts_from_map

DATA = Path(os.environ.get("CPT_SHARED_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"))
MAPS = DATA / "interaction" / "maps"
FT = MAPS / "DR_USA_Roundabout_FT.osm"
LN = MAPS / "DR_CHN_Roundabout_LN.osm"
FT_TRACKS = DATA / "interaction" / "recorded_trackfiles" / "DR_USA_Roundabout_FT" / "vehicle_tracks_000.csv"

needs_data = pytest.mark.skipif(not FT.exists(), reason=f"INTERACTION data not found at {DATA} (set CPT_SHARED_DATA)")


@pytest.fixture(scope="module")
def ft():
    if not FT.exists():
        pytest.skip(f"INTERACTION data not found at {DATA} (set CPT_SHARED_DATA)")
    return Scene.from_map(FT)


def _rules(lanelet_map):
    import lanelet2

    return {r.id: r for r in lanelet_map.regulatoryElementLayer if isinstance(r, lanelet2.core.RightOfWay)}


@needs_data
def test_ft_has_one_zone_per_entry(ft):
    assert [z.id for z in ft.zones] == [f"rule_{i}" for i in range(50001, 50008)]
    rules = _rules(ft.lanelet_map)
    topo = LaneletTopology(ft.lanelet_map)
    for z in ft.zones:
        rule = rules[z.rule_id]
        (y,), (r,) = rule.yieldLanelets(), rule.rightOfWayLanelets()
        assert y.id in z.merging.lanelet_ids and r.id in z.circulating.lanelet_ids
        # the circulating path stays on the ring; the merging path comes from outside it
        assert set(z.circulating.lanelet_ids) <= topo.ring
        assert z.merging.lanelet_ids[0] not in topo.ring
        cov = z.coverage()
        assert cov["merging_before"] >= 40.0 - 1e-6 and cov["circulating_before"] >= 60.0 - 1e-6
        assert cov["merging_after"] >= 20.0 - 1e-6 and cov["circulating_after"] >= 20.0 - 1e-6
        # the stop line is a few metres before the conflict point (up to ~14 m where the entry is long)
        assert -16.0 <= z.stop_line_s <= -2.0
        stop = np.array([[p.x, p.y] for p in rule.stopLine])
        assert np.min(np.linalg.norm(stop - z.point, axis=1)) < 18.0
        # the conflict point is where the entry's centerline meets the ring's: on the end of a lanelet of each
        ends_m = [centerline_xy(ft.lanelet_map.laneletLayer.get(i))[-1] for i in z.merging.lanelet_ids]
        ends_c = [centerline_xy(ft.lanelet_map.laneletLayer.get(i))[-1] for i in z.circulating.lanelet_ids]
        assert min(np.linalg.norm(np.array(ends_m) - z.point, axis=1)) < 1e-6
        assert min(np.linalg.norm(np.array(ends_c) - z.point, axis=1)) < 1e-6
        # s = 0 of both (smoothed) paths is within ~2 m of it, and s grows along the driving direction
        for p in (z.merging, z.circulating):
            s, d = p.frenet(z.point)
            assert abs(s) < 1e-6 and abs(d) < 2.5
            s_ends, _ = p.frenet(p.xy[[0, -1]])
            assert s_ends[0] < -39.0 and s_ends[1] > 19.0


@needs_data
def test_ft_two_entry_lanes_share_a_conflict_point(ft):
    # entries 30006 and 30023 (rules 50006, 50003) both yield to ring lanelet 30039 and join at its end
    np.testing.assert_allclose(ft.zone("rule_50006").point, ft.zone("rule_50003").point, atol=1e-6)
    assert ft.zone("rule_50006").stop_line_s > ft.zone("rule_50003").stop_line_s


@needs_data
def test_ft_tracks_have_continuous_s(ft):
    """On the (smoothed) paths the recorded vehicles' s advances like their speed: no jumps at lanelet kinks."""
    from cpt_predictor.data.tracks import read_tracks

    tracks = read_tracks(FT_TRACKS)
    worst, on_pairs = 0.0, 0
    for z in ft.zones:
        for p, params in ((z.merging, AssignmentParams()), (z.circulating, AssignmentParams(lateral_tol=4.0))):
            for _, t in tracks.iter_tracks():
                on, s, _ = assign_along_track(p, np.c_[t.x, t.y], t.psi_rad, params)
                both = on[1:] & on[:-1]
                if both.any():
                    excess = np.abs(np.diff(s) - np.hypot(t.vx, t.vy)[:-1] * 0.1)[both]
                    worst = max(worst, float(excess.max()))
                    on_pairs += int(both.sum())
    assert on_pairs > 50_000
    assert worst < 2.0


@needs_data
def test_ln_zones_per_yield_and_row_pair():
    if not LN.exists():
        pytest.skip(f"{LN} not found")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        zones = conflicts_from_map(load_lanelet_map(LN))
    # 16 (yield, right-of-way) pairs, plus the right-turn branches of yield lanelets 30027 and 30093 straight
    # into the outer ring lane, which no pair's merging path follows (zones of their own)
    assert len(zones) == 18
    assert {z.rule_id for z in zones} == {50001, 50002, 50003, 50004, 50005}
    ids = {z.id for z in zones}
    assert {"rule_50002_30093_30048", "rule_50001_30027_30085_30045", "rule_50002_30093_30076_30032"} <= ids
    skipped = sorted(str(w.message) for w in caught if issubclass(w.category, SceneWarning))
    assert len(skipped) == 2 and all("yield lanelet 30060" in m for m in skipped)
    for z in zones:
        assert z.coverage()["merging_before"] >= 40.0 - 1e-6 and z.coverage()["circulating_before"] >= 60.0 - 1e-6
        assert -25.0 <= z.stop_line_s <= 0.0
