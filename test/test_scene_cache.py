"""The scene cache: a map's zones built once, the same zones bit for bit from the cache, a changed map rebuilt."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scene_test_maps import merge_map, ring_map

from cpt_predictor.scene.conflicts import SceneWarning
from cpt_predictor.scene.scene import Scene
from cpt_predictor.scene.scene_cache import CACHE_ENV, SceneCache


def _entries(root):
    return sorted((root / "scenes").glob("*.pickle")) if (root / "scenes").is_dir() else []


def _same_zones(a: Scene, b: Scene) -> None:
    assert [z.id for z in a.zones] == [z.id for z in b.zones]
    for za, zb in zip(a.zones, b.zones, strict=True):
        assert (za.stop_line_s, za.rule_id, za.kind) == (zb.stop_line_s, zb.rule_id, zb.kind)
        np.testing.assert_array_equal(za.point, zb.point)
        for pa, pb in ((za.merging, zb.merging), (za.circulating, zb.circulating)):
            assert (pa.name, pa.lanelet_ids, pa.s_origin, pa.length, pa.half_width) == (
                pb.name, pb.lanelet_ids, pb.s_origin, pb.length, pb.half_width)
            for name in ("xy", "arclength", "_seg_dir", "_seg_heading"):
                np.testing.assert_array_equal(getattr(pa, name), getattr(pb, name), err_msg=name)
            assert not pb.xy.flags.writeable
            pts = pa.xy[::3] + 0.7  # projections agree too (what the replay uses)
            np.testing.assert_array_equal(np.stack(pa.project(pts)), np.stack(pb.project(pts)))


def test_a_cached_scene_is_the_built_one_and_a_changed_map_is_rebuilt(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(root))
    osm = ring_map(tmp_path / "ring.osm")[0]
    built = Scene.from_map(osm)
    assert len(_entries(root)) == 1
    cached = Scene.from_map(osm)
    assert len(_entries(root)) == 1
    _same_zones(built, cached)
    assert cached.coordinates == built.coordinates and cached.kind == built.kind
    assert cached._lanelet_map is None  # the map is loaded only when asked for
    assert len(cached.lanelet_map.laneletLayer) == len(built.lanelet_map.laneletLayer)
    # other options: another entry
    Scene.from_map(osm, after=25.0)
    assert len(_entries(root)) == 2
    # the same path with other contents: its own zones, not the cached ones
    merge_map(osm)
    changed = Scene.from_map(osm)
    assert len(_entries(root)) == 3
    monkeypatch.setenv(CACHE_ENV, "off")
    _same_zones(Scene.from_map(osm), changed)
    assert [z.id for z in changed.zones] != [z.id for z in built.zones] or not np.array_equal(
        changed.zones[0].merging.xy, built.zones[0].merging.xy)


def test_off_an_unreadable_entry_and_warnings(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    osm = ring_map(tmp_path / "ring.osm")[0]
    monkeypatch.setenv(CACHE_ENV, "off")
    Scene.from_map(osm)
    assert not root.exists()
    monkeypatch.setenv(CACHE_ENV, str(root))
    built = Scene.from_map(osm)
    (entry,) = _entries(root)
    entry.write_bytes(b"not a pickle")  # truncated or of another format: rebuilt and rewritten
    _same_zones(built, Scene.from_map(osm))
    assert entry.read_bytes() != b"not a pickle"
    # a hit warns what the build warned
    cache = SceneCache.for_map(osm, ("test",))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.warn("rule 7: paths never meet, skipped", SceneWarning, stacklevel=1)
    assert cache.store(built.zones, built.coordinates, caught)
    with pytest.warns(SceneWarning, match="rule 7: paths never meet"):
        zones, coordinates = cache.load()
    assert coordinates == built.coordinates and [z.id for z in zones] == [z.id for z in built.zones]
    # a cache directory that cannot be written: built as without a cache
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(CACHE_ENV, str(blocker))
    _same_zones(built, Scene.from_map(osm))
