"""A scene: the conflict zones of one map (or YAML file) and how objects relate to them.

``Scene`` goes from raw object states ``(x, y, heading)`` to ``(zone, role, s, d)``:

* offline, :meth:`Scene.assign_track` for one track's time series;
* online, :meth:`Scene.tracker_factories` gives a fresh :class:`PathTracker` per path (one per
  object), or :class:`SceneTracker` keeps them per object id.

Path keys are ``"<zone id>/<role>"`` with role ``merging`` or ``circulating``.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from cpt_predictor.scene.assignment import AssignmentParams, PathTracker, assign_along_track
from cpt_predictor.scene.conflicts import ROLES, ConflictError, ConflictZone, Role, path_key
from cpt_predictor.scene.map_loading import MapCoordinates
from cpt_predictor.scene.reference_path import ReferencePath
from cpt_predictor.scene.routes import scene_exits


@dataclass(frozen=True)
class Membership:
    """An object on one path of one zone at one sample."""

    zone_id: str
    role: Role
    s: float
    d: float


def with_exits(zones: Iterable[ConflictZone], lanelet_map) -> list[ConflictZone]:
    """``zones`` with their circulating paths' exits from the map (:func:`cpt_predictor.scene.routes.scene_exits`)."""
    zones = list(zones)
    if lanelet_map is None:
        return zones
    exits = scene_exits(zones, lanelet_map)
    return [replace(z, circulating_exits=exits[str(z.id)]) for z in zones]


class Scene:
    """The conflict zones of a map; ``.zones`` in a stable order, ``.zone(id)``, ``.paths``."""

    def __init__(self, zones: Iterable[ConflictZone], lanelet_map=None, source: str = "") -> None:
        """Scene of ``zones`` (ids must be unique); ``lanelet_map`` is kept for drawing, if given."""
        self.zones: tuple[ConflictZone, ...] = tuple(zones)
        self._lanelet_map = lanelet_map
        self._map_loader: Callable[[], object] | None = None  # a cached scene loads its map when asked
        self.source = source
        #: How the map was placed (``MapCoordinates``; None for zones not from a map file).
        self.coordinates: MapCoordinates | None = None
        self._by_id: dict[str, ConflictZone] = {}
        for z in self.zones:
            if z.id in self._by_id:
                raise ConflictError(f"{source or 'scene'}: zone id {z.id!r} is used twice")
            self._by_id[z.id] = z

    @property
    def lanelet_map(self):  # lanelet2.core.LaneletMap or None
        """The Lanelet2 map the zones come from (a scene from the cache loads it on first use), or None."""
        if self._lanelet_map is None and self._map_loader is not None:
            self._lanelet_map, self._map_loader = self._map_loader(), None
        return self._lanelet_map

    def __repr__(self) -> str:
        return f"Scene({len(self.zones)} zones from {self.source or '<memory>'}: {', '.join(self._by_id)})"

    def __len__(self) -> int:
        return len(self.zones)

    def __iter__(self) -> Iterator[ConflictZone]:
        return iter(self.zones)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_map(
        cls,
        osm_path: str | os.PathLike[str],
        origin: tuple[float, float] = (0.0, 0.0),
        projector: str = "auto",
        **options: float,
    ) -> Scene:
        """Zones from the RightOfWay rules of a Lanelet2 map (options: see ``conflicts_from_map``).

        ``projector`` and ``origin``: how the map's coordinates are made
        (:func:`~cpt_predictor.scene.map_loading.load_map_with_coordinates`; Autoware's maps: their
        ``local_x`` / ``local_y``).

        The zones come from the user's cache when this map file (its bytes), these options and this code
        built them before (:mod:`~cpt_predictor.scene.scene_cache`; ``CPT_PREDICTOR_CACHE=off``: never);
        the Lanelet2 map is then loaded only when :attr:`lanelet_map` is asked for.
        """
        from cpt_predictor.scene.map_loading import load_lanelet_map, load_map_with_coordinates
        from cpt_predictor.scene.scene_cache import SceneCache

        cache = SceneCache.for_map(osm_path, (origin, projector, sorted(options.items())))
        hit = cache.load() if cache is not None else None
        if hit is not None:
            zones, coordinates = hit
            scene = cls(zones, source=str(osm_path))
            scene._map_loader = functools.partial(load_lanelet_map, osm_path, origin, projector=projector)
        else:
            import warnings

            from cpt_predictor.scene.map_zones import conflicts_from_map

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                lanelet_map, coordinates = load_map_with_coordinates(osm_path, origin, projector=projector)
                zones = conflicts_from_map(lanelet_map, **options)
                zones = with_exits(zones, lanelet_map)  # the circulating paths' exits (the route model's)
            for w in caught:  # as they came (the cache keeps them for its hits)
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
            if not zones:
                raise ConflictError(f"{osm_path}: no conflict zones found (no usable RightOfWay regulatory elements)")
            if cache is not None:
                cache.store(zones, coordinates, caught)
            scene = cls(zones, lanelet_map, source=str(osm_path))
        scene.coordinates = coordinates
        return scene

    @classmethod
    def from_yaml(
        cls,
        path: str | os.PathLike[str],
        map_path: str | os.PathLike[str] | None = None,
        origin: tuple[float, float] | None = None,
        projector: str = "auto",
    ) -> Scene:
        """Zones from a YAML scene file (``conflicts_from_yaml``).

        The map for lanelet sequences is ``map_path`` or the file's own ``map:`` key (relative to the
        YAML file); the origin is ``origin``, the file's ``origin: [lat, lon]`` key, or (0, 0).
        """
        import yaml

        from cpt_predictor.scene.map_loading import load_lanelet_map
        from cpt_predictor.scene.zone_file import conflicts_from_yaml  # Lanelet2 only where needed

        p = Path(path)
        try:
            doc = yaml.safe_load(p.read_text())
        except OSError as exc:
            raise ConflictError(f"{p}: cannot read scene file: {exc}") from exc
        except yaml.YAMLError as exc:
            raise ConflictError(f"{p}: not valid YAML: {exc}") from exc
        lanelet_map = None
        if map_path is None and isinstance(doc, dict) and doc.get("map") is not None:
            if not isinstance(doc["map"], str):
                raise ConflictError(f"{p}: 'map' must be a file path, got {doc['map']!r}")
            map_path = p.parent / doc["map"]
        if origin is None and isinstance(doc, dict) and doc.get("origin") is not None:
            o = doc["origin"]
            if not (isinstance(o, list) and len(o) == 2 and all(isinstance(v, (int, float)) for v in o)):
                raise ConflictError(f"{p}: 'origin' must be [lat, lon], got {o!r}")
            origin = (float(o[0]), float(o[1]))
        if map_path is not None:
            lanelet_map = load_lanelet_map(map_path, origin or (0.0, 0.0), projector=projector)
        return cls(with_exits(conflicts_from_yaml(p, lanelet_map), lanelet_map), lanelet_map, source=str(p))

    # ------------------------------------------------------------------ access
    def zone(self, zone_id: str) -> ConflictZone:
        """The zone with ``zone_id``; KeyError lists the known ids."""
        try:
            return self._by_id[str(zone_id)]
        except KeyError:
            raise KeyError(f"no zone {zone_id!r} in the scene (zones: {', '.join(self._by_id)})") from None

    @functools.cached_property
    def paths(self) -> dict[str, ReferencePath]:
        """Every path by key ``"<zone id>/<role>"``, zone order, merging first."""
        return {path_key(z.id, role): z.path(role) for z in self.zones for role in ROLES}

    @property
    def kind(self) -> str:
        """``"junction"`` or ``"roundabout"`` if every zone is of that kind (:attr:`ConflictZone.kind`), else
        ``"mixed"``."""
        kinds = {z.kind for z in self.zones}
        return kinds.pop() if len(kinds) == 1 else "mixed"

    @functools.cached_property
    def distinct_paths(self) -> list[ReferencePath]:
        """One path per distinct polyline (the zones of a junction route share it), in zone order."""
        seen: set[bytes] = set()
        out = []
        for p in self.paths.values():
            key = p.xy.tobytes()
            if key not in seen:
                seen.add(key)
                out.append(p)
        return out

    def bounds(self, margin: float = 0.0) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of all paths, widened by ``margin``."""
        xy = np.concatenate([p.xy for p in self.paths.values()])
        lo, hi = xy.min(axis=0) - margin, xy.max(axis=0) + margin
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    # ------------------------------------------------------------------ assignment
    def assign_track(
        self, xy: ArrayLike, heading: ArrayLike, params: AssignmentParams | None = None, **overrides: float
    ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``{path key: (on, s, d)}`` of one track's time series on every path (``assign_along_track``)."""
        return {k: assign_along_track(p, xy, heading, params, **overrides) for k, p in self.paths.items()}

    def tracker_factories(
        self, params: AssignmentParams | None = None, **overrides: float
    ) -> dict[str, Callable[[], PathTracker]]:
        """``{path key: factory of a fresh PathTracker}`` (one tracker per object and path)."""
        return {k: functools.partial(PathTracker, p, params, **overrides) for k, p in self.paths.items()}


class SceneTracker:
    """Online assignment of many objects to every path of a scene, one sample at a time."""

    def __init__(self, scene: Scene, params: AssignmentParams | None = None, **overrides: float) -> None:
        """Trackers for ``scene`` with the given tolerances."""
        self.scene = scene
        self._factories = scene.tracker_factories(params, **overrides)
        self._objects: dict[str, dict[str, PathTracker]] = {}

    def update(self, object_id: str, x: float, y: float, heading: float) -> list[Membership]:
        """The zones/roles the object is on after this sample (with its s, d there)."""
        trackers = self._objects.get(object_id)
        if trackers is None:
            trackers = self._objects[object_id] = {k: f() for k, f in self._factories.items()}
        out = []
        for z in self.scene.zones:
            for role in ROLES:
                on, s, d = trackers[path_key(z.id, role)].update(x, y, heading)
                if on:
                    out.append(Membership(z.id, role, s, d))
        return out

    def forget(self, object_id: str) -> None:
        """Drop an object's state (it left, or its track broke)."""
        self._objects.pop(object_id, None)

    @property
    def object_ids(self) -> list[str]:
        """Objects with state."""
        return list(self._objects)
