"""Autoware's Lanelet2 maps: real lat/lon, local_x / local_y on every node, an MGRS code.

A synthetic roundabout (``simulate``; INTERACTION's convention) rewritten in Autoware's format at a
real place (:mod:`autoware_maps`: Nishi-Shinjuku, MGRS 54SUE) must give the same conflict zones, in the
local frame its tracker publishes in, and the same predictions for the same traffic (the tracks
moved into that frame) as the original. Loading it the INTERACTION way (UTM at 0, 0) is what the
node did before: every node refused.
"""

from __future__ import annotations

import numpy as np
import pytest
from autoware_maps import SHINJUKU, autoware_copy

from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.online.offline import predict_tracks
from cpt_predictor.scene.map_loading import MapError, load_map_with_coordinates
from cpt_predictor.scene.scene import Scene
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario

pytestmark = pytest.mark.timeout(180)


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    d = tmp_path_factory.mktemp("autoware_map")
    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=40.0, seed=7)), d)
    aw = autoware_copy(files["map"], d / "lanelet2_map.osm")
    return {"dir": d, "files": files, "autoware": aw}


def test_the_copy_is_in_autowares_format(maps):
    aw = maps["autoware"]
    assert aw.mgrs_code == "54SUE"
    _, coords = load_map_with_coordinates(aw.path)
    assert coords.projector == "local" and coords.mgrs_codes == ("54SUE",)
    assert coords.describe() == "local_x/local_y (MGRS 54SUE)"
    lanelet_map, _ = load_map_with_coordinates(aw.path, projector="utm", origin=SHINJUKU)
    p = next(iter(lanelet_map.pointLayer))
    assert abs(p.x) < 500 and abs(p.y) < 500, "lat/lon are real: UTM at the origin puts them near it"
    with pytest.raises(MapError, match="parse error"):  # INTERACTION's projection of a real place: refused
        load_map_with_coordinates(aw.path, projector="utm")


def test_the_autoware_map_gives_the_same_zones_in_the_local_frame(maps):
    original, aw = Scene.from_map(maps["files"]["map"]), Scene.from_map(maps["autoware"].path)
    offset = np.array(maps["autoware"].offset)
    assert [z.id for z in original.zones] == [z.id for z in aw.zones]
    for z0, z1 in zip(original.zones, aw.zones, strict=True):
        assert np.abs(np.asarray(z0.point) + offset - np.asarray(z1.point)).max() < 1e-6
        assert (z0.stop_line_s is None) == (z1.stop_line_s is None)
        assert z0.stop_line_s is None or abs(z0.stop_line_s - z1.stop_line_s) < 1e-6
        for role in ("merging", "circulating"):
            assert np.abs(z0.path(role).xy + offset - z1.path(role).xy).max() < 1e-6


def test_the_autoware_map_gives_the_same_predictions(maps):
    from cpt_predictor.data.tracks import read_tracks

    model = load_model(default_model_path())
    tracks = read_tracks(maps["files"]["tracks"])
    dx, dy = maps["autoware"].offset
    moved = TrackTable(tracks.track_id, tracks.frame_id, tracks.timestamp_ms, tracks.agent_type, tracks.x + dx,
                       tracks.y + dy, tracks.vx, tracks.vy, tracks.psi_rad, tracks.length, tracks.width)
    want = predict_tracks(Scene.from_map(maps["files"]["map"]).zones, model, tracks, "x").rows()
    got = predict_tracks(Scene.from_map(maps["autoware"].path).zones, model, moved, "x").rows()
    assert len(want) > 20 and [(r["timestamp_ms"], r["target_id"], r["interacting_id"]) for r in got] == [
        (r["timestamp_ms"], r["target_id"], r["interacting_id"]) for r in want]
    # The geometry agrees to ~1e-10 m; so do the kinematic inputs of every pair.
    for a, b in zip(want, got, strict=True):
        for k in ("p_interacting_yields", "ttc_target", "ttc_interacting", "s_target", "s_interacting", "u_pass_yield"):
            assert b[k] == pytest.approx(a[k], rel=1e-7, abs=1e-7), (k, a, b)
    # The predictions agree to 1e-6 but where the interactive model's yield outcome is discontinuous
    # in its inputs (1e-10 m moved u_yield by 4.2 in 1 of 180 pair-frames here): its decision agrees.
    same = sum(abs(a["p_pass"] - b["p_pass"]) <= 1e-6 for a, b in zip(want, got, strict=True))
    assert same >= 0.97 * len(want), f"{len(want) - same} of {len(want)} pair-frames differ"
    assert all(a["decision"] == b["decision"] for a, b in zip(want, got, strict=True))


def test_a_map_whose_nodes_are_half_tagged_is_refused(maps, tmp_path):
    text = maps["autoware"].path.read_text()
    first = text.index('<tag k="local_x"')
    half = text[:first] + text[first:].replace('<tag k="local_x"', '<tag k="x_local"', 40)
    (tmp_path / "half.osm").write_text(half)
    with pytest.raises(MapError, match=r"carry local_x / local_y tags, the others not"):
        load_map_with_coordinates(tmp_path / "half.osm")
    with pytest.raises(MapError, match="map_projector is 'local' but"):
        load_map_with_coordinates(maps["files"]["map"], projector="local")


def test_an_empty_map_name_is_one_clear_error():
    with pytest.raises(MapError, match="no map given"):
        load_map_with_coordinates("")


def test_the_binary_map_format_of_autowares_vector_map_message_loads_with_the_same_zones(maps, tmp_path):
    """Autoware's ``LaneletMapBin.data`` is a boost binary archive of the map then the id counter, what
    lanelet2's ``.bin`` writer writes; a ``.bin`` loads as written (coordinates already local)."""
    import lanelet2.io
    from lanelet2.projection import UtmProjector

    lanelet_map, _ = load_map_with_coordinates(maps["autoware"].path)
    lanelet2.io.write(str(tmp_path / "map.bin"), lanelet_map, UtmProjector(lanelet2.io.Origin(0.0, 0.0)))
    assert (tmp_path / "map.bin").read_bytes()[8:30] == b"serialization::archive"
    a, b = Scene.from_map(maps["autoware"].path), Scene.from_map(tmp_path / "map.bin")
    assert b.coordinates.projector == "bin"
    for z0, z1 in zip(a.zones, b.zones, strict=True):
        assert z0.id == z1.id and np.array_equal(z0.path("merging").xy, z1.path("merging").xy)
