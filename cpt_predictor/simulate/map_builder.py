"""Shared pieces of the synthetic Lanelet2 maps: geometry helpers, id allocation, the map record.

The maps are built with the lanelet2 Python API and written like the INTERACTION maps
(``lanelet2.io.write(path, map, UtmProjector(Origin(0, 0)))``), so that
``lanelet2.io.load(path, UtmProjector(Origin(0, 0)))`` gives back the same metric x/y.

Conventions taken from the INTERACTION maps (checked on ``DR_USA_Roundabout_FT.osm``):

* lanelets carry ``type=lanelet, subtype=road, location=urban, one_way=yes``; every line string
  has a ``type`` (``curbstone``, ``line_thin``, ``virtual``, ``stop_line``);
* ids: points from 1000, line strings from 10000, lanelets from 30000, regulatory elements
  from 50000;
* a conflict (merge) is a RightOfWay regulatory element whose ``yield`` lanelet (the entry) and
  ``right_of_way`` lanelet (the priority lanelet *arriving* at the merge) end on the same cross
  section, i.e. have the same successor lanelet in the routing graph; its ``ref_line`` is the
  stop line across the entry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Attributes of every lanelet (as in the INTERACTION maps).
LANELET_ATTRIBUTES = {"type": "lanelet", "subtype": "road", "location": "urban", "one_way": "yes"}
#: First id of each primitive kind (INTERACTION numbering).
FIRST_POINT_ID = 1000
FIRST_LINESTRING_ID = 10000
FIRST_LANELET_ID = 30000
FIRST_REGELEM_ID = 50000


@dataclass(frozen=True)
class ConflictZoneSpec:
    """One RightOfWay rule of a synthetic map, as built (ids are those written to the OSM file).

    ``stop_line_s`` is the stop line's signed arc position on the yield lanelet's centerline
    relative to the conflict point (the yield lanelet's end), so it is negative.
    ``priority_clear_s`` is the same for the priority (circulating) path: the last point before
    the conflict point where its centerline is still a lane width from the entry's centerline
    (a circulating vehicle waiting for a merging one keeps its front behind it).
    """

    regulatory_element_id: int
    yield_lanelet_id: int
    right_of_way_lanelet_id: int
    merge_lanelet_id: int
    stop_line_id: int
    conflict_point: tuple[float, float]
    stop_line_s: float
    priority_clear_s: float


@dataclass
class SyntheticMap:
    """A built synthetic map: the lanelet2 map plus what the scenario generator needs to drive on it.

    ``sources`` are the lanelets where vehicles appear, ``sinks`` where they leave; ``routes``
    maps a source lanelet id to the sink lanelet ids reachable from it that drivers choose
    among; ``priority_lanelets`` are the lanelets of circulating (priority) traffic.
    """

    kind: str
    lanelet_map: object  # lanelet2.core.LaneletMap
    zones: list[ConflictZoneSpec]
    sources: list[int]
    sinks: list[int]
    routes: dict[int, list[int]]
    priority_lanelets: frozenset[int]
    parameters: dict[str, float] = field(default_factory=dict)


class IdAllocator:
    """Sequential ids per primitive kind, in the INTERACTION ranges."""

    def __init__(self) -> None:
        self._next = {
            "point": FIRST_POINT_ID,
            "linestring": FIRST_LINESTRING_ID,
            "lanelet": FIRST_LANELET_ID,
            "regelem": FIRST_REGELEM_ID,
        }
        self._limit = {
            "point": FIRST_LINESTRING_ID,
            "linestring": FIRST_LANELET_ID,
            "lanelet": FIRST_REGELEM_ID,
            "regelem": 10 * FIRST_REGELEM_ID,
        }

    def take(self, kind: str) -> int:
        """The next id of ``kind`` (point, linestring, lanelet, regelem)."""
        i = self._next[kind]
        if i >= self._limit[kind]:
            raise ValueError(f"too many {kind} primitives for the INTERACTION id range (next id {i})")
        self._next[kind] = i + 1
        return i


class LaneletFactory:
    """Creates lanelet2 points, line strings and lanelets with fresh ids."""

    def __init__(self) -> None:
        import lanelet2.core as lc

        self._lc = lc
        self.ids = IdAllocator()

    def point(self, xy: np.ndarray) -> object:
        """A Point3d at ``xy`` (z = 0)."""
        return self._lc.Point3d(self.ids.take("point"), float(xy[0]), float(xy[1]), 0.0)

    def points(self, xy: np.ndarray) -> list:
        """Point3d objects for an (n, 2) array."""
        return [self.point(p) for p in np.asarray(xy, dtype=float)]

    def linestring(self, points: list, line_type: str, subtype: str | None = None) -> object:
        """A LineString3d of existing points with ``type`` (and ``subtype``) attributes."""
        attrs = {"type": line_type}
        if subtype:
            attrs["subtype"] = subtype
        return self._lc.LineString3d(self.ids.take("linestring"), list(points), self._lc.AttributeMap(attrs))

    def lanelet(self, left: object, right: object) -> object:
        """A road lanelet with INTERACTION's attributes."""
        return self._lc.Lanelet(self.ids.take("lanelet"), left, right, self._lc.AttributeMap(LANELET_ATTRIBUTES))

    def right_of_way(self, right_of_way: object, yield_lanelet: object, stop_line: object) -> object:
        """A RightOfWay regulatory element, attached to both lanelets (as the INTERACTION maps do)."""
        re = self._lc.RightOfWay(
            self.ids.take("regelem"),
            self._lc.AttributeMap({"type": "regulatory_element", "subtype": "right_of_way"}),
            [right_of_way],
            [yield_lanelet],
            stop_line,
        )
        yield_lanelet.addRegulatoryElement(re)
        right_of_way.addRegulatoryElement(re)
        return re


# --- plane geometry --------------------------------------------------------------------------


def unit(angle: float | np.ndarray) -> np.ndarray:
    """Unit vector(s) at ``angle`` (rad), shape (..., 2)."""
    angle = np.asarray(angle, dtype=float)
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def hermite_curve(p0: np.ndarray, heading0: float, p1: np.ndarray, heading1: float, step: float) -> np.ndarray:
    """A cubic Hermite curve from ``p0`` (heading0) to ``p1`` (heading1), points about ``step`` m apart.

    Tangent magnitudes are the chord length, which for moderate turns gives a curve close to a
    circular arc.  Endpoints are exactly ``p0`` and ``p1``.
    """
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    chord = float(np.linalg.norm(p1 - p0))
    m0 = unit(heading0) * chord
    m1 = unit(heading1) * chord
    dense = np.linspace(0.0, 1.0, 400)[:, None]
    h00 = 2 * dense**3 - 3 * dense**2 + 1
    h10 = dense**3 - 2 * dense**2 + dense
    h01 = -2 * dense**3 + 3 * dense**2
    h11 = dense**3 - dense**2
    pts = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
    return resample(pts, step)


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """Points along a polyline about ``step`` m apart (at least 2), keeping both endpoints."""
    pts = np.asarray(points, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    n = max(2, int(np.ceil(s[-1] / step)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])])


def left_normals(points: np.ndarray) -> np.ndarray:
    """Unit left normals at the vertices of a polyline (from the averaged adjacent tangents)."""
    pts = np.asarray(points, dtype=float)
    d = np.gradient(pts, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.column_stack([-d[:, 1], d[:, 0]])


def blended_offsets(
    center: np.ndarray,
    half_width: float,
    start_normal: np.ndarray | None = None,
    end_normal: np.ndarray | None = None,
    blend_length: float = 8.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Left and right bounds of a lane around ``center``, offset by ``half_width`` along the normals.

    Where a lanelet joins another whose cross section is not perpendicular to this centerline
    (a merge or diverge at an angle), ``start_normal``/``end_normal`` give the joining cross
    section's direction; the offset direction turns smoothly (smoothstep over ``blend_length`` m)
    from that direction into the local normal, so the bounds end exactly on the other lanelet's
    bound points without a kink.
    """
    center = np.asarray(center, dtype=float)
    normals = left_normals(center)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(center, axis=0), axis=1))])
    length = s[-1]

    def smoothstep(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, 0.0, 1.0)
        return x * x * (3 - 2 * x)

    if end_normal is not None:
        w = smoothstep((s - (length - blend_length)) / blend_length)[:, None]
        normals = (1 - w) * normals + w * np.asarray(end_normal, dtype=float)
    if start_normal is not None:
        w = smoothstep((blend_length - s) / blend_length)[:, None]
        normals = (1 - w) * normals + w * np.asarray(start_normal, dtype=float)
    # scale so the offset keeps the half width measured along the blended direction
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return center + half_width * normals, center - half_width * normals


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point to a polyline (vectorized over points and segments)."""
    p = np.asarray(points, dtype=float)[:, None, :]
    a = np.asarray(polyline, dtype=float)[None, :-1, :]
    b = np.asarray(polyline, dtype=float)[None, 1:, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-12), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.min(np.linalg.norm(p - closest, axis=-1), axis=1)


def stop_line_arc_position(entry_center: np.ndarray, priority_center: np.ndarray, clearance: float) -> float:
    """Arc position (from the entry's start) of the stop line: the last centerline point before the
    merge at which the entry centerline is still ``clearance`` m from the priority centerline.

    With the arguments swapped it gives the priority path's clearance point."""
    entry = resample(entry_center, 0.1)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(entry, axis=0), axis=1))])
    dist = polyline_distance(entry, priority_center)
    far = np.nonzero(dist >= clearance)[0]
    if far.size == 0:
        raise ValueError(f"the entry centerline never gets {clearance} m away from the priority lane")
    return float(s[far[-1]])


def write_map(synthetic: SyntheticMap, path: str | Path) -> Path:
    """Write the map as OSM the INTERACTION way: UTM projector with origin (0, 0)."""
    import lanelet2
    from lanelet2.io import Origin
    from lanelet2.projection import UtmProjector

    path = Path(path)
    lanelet2.io.write(str(path), synthetic.lanelet_map, UtmProjector(Origin(0.0, 0.0)))
    return path


def load_map(path: str | Path) -> object:
    """Load an OSM map with the INTERACTION projection (UTM, origin (0, 0)); a clear error if it fails."""
    import lanelet2
    from lanelet2.io import Origin
    from lanelet2.projection import UtmProjector

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such map file")
    try:
        return lanelet2.io.load(str(path), UtmProjector(Origin(0.0, 0.0)))
    except Exception as exc:  # lanelet2 raises its own exception types
        raise ValueError(f"{path}: lanelet2 cannot load the map: {exc}") from exc


def routing_graph(lanelet_map: object) -> object:
    """The routing graph for German vehicle rules (as used for the INTERACTION maps)."""
    import lanelet2

    rules = lanelet2.traffic_rules.create(
        lanelet2.traffic_rules.Locations.Germany, lanelet2.traffic_rules.Participants.Vehicle
    )
    return lanelet2.routing.RoutingGraph(lanelet_map, rules)
