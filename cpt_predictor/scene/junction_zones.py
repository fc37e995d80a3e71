"""Conflict zones at junctions: every pair of routes through a RightOfWay rule's lanelets that meet.

At a roundabout entry the yielding car merges into the ring and the priority car circulates on it:
one merging and one circulating path per (yield lanelet, right-of-way lanelet) pair describe the
conflict (:mod:`cpt_predictor.scene.map_zones`).  At a junction both cars have choices: the car on
the yield lanelet goes straight, turns left or right; the car on the right-of-way lanelet may come
from a side road, turn off before the conflict or turn across it; a rule may list several
right-of-way lanelets (both directions of the main road, the lanes of a multi-lane road).  So here
every *route* through the yield lanelet (its predecessors up to ``before`` m and its successors up to
``ahead`` m, each branch of the routing graph) is paired with every route through a right-of-way
lanelet, and each pair whose centerlines meet (:func:`first_conflict`: they cross, or run together
where one merges into the other) after the two lanelets begin gives a zone.  Pairs of routes that
share their lanelets up to the conflict point and meet at the same place are one zone.

Paths are per route, not per zone: every zone of the same route gets the same smoothed polyline
(:func:`route_polyline`) with its own conflict point as the origin, so the path assignment can be
computed once per distinct route (:func:`shared_geometry`).

The stop line of a rule without one (``ref_line``) is the map's ``stop_line`` line string that
crosses the merging path closest before the conflict point (:func:`map_stop_lines`): INTERACTION's
DR_USA_Intersection_GL has a rule whose stop line is tagged as a right-of-way member.  A rule that
refers to a stop sign (``traffic_sign`` of subtype :data:`STOP_SIGN_SUBTYPES`) makes its zones
stop-controlled.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import lanelet2
import numpy as np
from numpy.typing import NDArray

from cpt_predictor.scene.conflict_geometry import first_conflict, line_crossing_s, stop_line_position
from cpt_predictor.scene.conflicts import ConflictZone, SceneWarning, path_key
from cpt_predictor.scene.lanelet_paths import LaneletTopology, chain_and_starts
from cpt_predictor.scene.polylines import cut_polyline, extended_straight, smooth_polyline
from cpt_predictor.scene.reference_path import ReferencePath

#: Traffic-sign subtypes that mean "stop" (MUTCD R1-1 as in the INTERACTION maps; Germany's Vienna-convention 206).
STOP_SIGN_SUBTYPES = frozenset({"usR1-1", "de206", "stop", "stop_sign"})
#: A conflict point closer than this (m) to where the two routes' lanelets begin is where two lanelets
#: leave the same point (a fork), not a conflict.
FORK_CLEARANCE = 0.5
#: Conflict points of the same two routes' lanelets closer than this (m) are one zone.
SAME_POINT = 1.0
#: A stop line found on the map (:func:`map_stop_lines`) must lie at most this far (m) before the conflict point.
MAX_MAP_STOP_LINE_DIST = 30.0


class RouteChains:
    """The centerline and lanelet start arc lengths of routes, and lanelet widths, computed once per map."""

    def __init__(self, topo: LaneletTopology) -> None:
        self.topo = topo
        self._chains: dict[tuple[int, ...], tuple[NDArray, NDArray]] = {}
        self._widths: dict[int, float] = {}

    def chain(self, ids: tuple[int, ...]) -> tuple[NDArray, NDArray]:
        """(xy, starts) of the lanelets ``ids`` (:func:`~cpt_predictor.scene.lanelet_paths.chain_and_starts`)."""
        got = self._chains.get(ids)
        if got is None:
            layer = self.topo.lanelet_map.laneletLayer
            got = self._chains[ids] = chain_and_starts([layer.get(i) for i in ids])
        return got

    def width(self, lanelet_id: int) -> float:
        """:func:`lanelet_width` of a lanelet."""
        got = self._widths.get(lanelet_id)
        if got is None:
            got = self._widths[lanelet_id] = lanelet_width(self.topo.lanelet_map.laneletLayer.get(lanelet_id))
        return got


@dataclass(frozen=True)
class Route:
    """A chain of lanelets through one lanelet of a rule: ``ids`` in driving order, ``k`` the rule's lanelet."""

    ids: tuple[int, ...]
    k: int


def backward_chains(topo: LaneletTopology, lanelet, length: float) -> list[list]:
    """Every predecessor chain of ``lanelet`` (driving order, without it) covering ``length`` m or to a source."""
    out: list[list] = []

    def grow(chain: list, covered: float) -> None:
        cur = chain[0] if chain else lanelet
        used = {c.id for c in chain} | {lanelet.id}
        options = [p for p in topo.previous(cur) if p.id not in used] if covered < length else []
        if not options:
            out.append(list(chain))
            return
        for p in options:
            grow([p, *chain], covered + topo.length(p))

    grow([], 0.0)
    return out


def routes_through(topo: LaneletTopology, lanelet, before: float, ahead: float) -> list[Route]:
    """Every route through ``lanelet``: each predecessor chain (``before`` m) with each successor chain
    (``ahead`` m)."""
    backs = backward_chains(topo, lanelet, before)
    out = []
    for back in backs:
        for tail in topo.forward_tree(lanelet, ahead, exclude=[ll.id for ll in back]):
            out.append(Route(tuple(ll.id for ll in [*back, lanelet, *tail]), len(back)))
    return out


@dataclass(frozen=True)
class RouteConflict:
    """Where a merging route meets a circulating route (arc lengths along each route's raw centerline)."""

    merging: Route
    circulating: Route
    point: NDArray[np.float64]
    s_merging: float
    s_circulating: float
    kind: str


def route_conflict(chains: RouteChains, m: Route, c: Route, search_ahead: float, merge_tolerance: float,
                   merge_length: float) -> RouteConflict | None:
    """The first conflict of route ``m`` with route ``c``, each from its rule lanelet on to ``search_ahead`` m past
    that lanelet's end, or None."""
    xy_m, starts_m = chains.chain(m.ids)
    xy_c, starts_c = chains.chain(c.ids)
    a0 = float(starts_m[m.k]) + FORK_CLEARANCE
    a1 = float(starts_m[m.k + 1]) + search_ahead
    b0 = float(starts_c[c.k]) + FORK_CLEARANCE
    if a1 <= a0 or starts_c[-1] <= b0:
        return None
    part_m = cut_polyline(xy_m, a0, a1)
    part_c = cut_polyline(xy_c, b0, float(starts_c[c.k + 1]) + search_ahead)
    if np.any(part_m.min(axis=0) > part_c.max(axis=0) + merge_tolerance) or \
            np.any(part_c.min(axis=0) > part_m.max(axis=0) + merge_tolerance):
        return None  # the bounding boxes do not overlap: they never meet
    geo = first_conflict(part_m, [(part_c, b0)], merge_tolerance, merge_length)
    if geo is None:
        return None
    return RouteConflict(m, c, np.asarray(geo.point, float), a0 + geo.s_merging, geo.s_circulating, geo.kind)


def lanelet_at(route: Route, chains: RouteChains, s: float) -> int:
    """Index (into ``route.ids``) of the lanelet holding arc length ``s`` of the route's raw centerline."""
    _, starts = chains.chain(route.ids)
    return int(min(np.searchsorted(starts[1:], s - 1e-6), len(route.ids) - 1))


def conflict_key(chains: RouteChains, rc: RouteConflict) -> tuple:
    """What makes two route conflicts the same zone: the lanelets of both routes up to the conflict point."""
    km = lanelet_at(rc.merging, chains, rc.s_merging)
    kc = lanelet_at(rc.circulating, chains, rc.s_circulating)
    return rc.merging.ids[:km + 1], rc.circulating.ids[:kc + 1]


def route_polyline(chains: RouteChains, route: Route, before: float, after: float, smoothing: float
                   ) -> tuple[NDArray[np.float64], float]:
    """The route's centerline, extended straight where the map ends (``before`` m before its rule lanelet,
    ``after`` m past its end) and smoothed with a Gaussian of ``smoothing`` m; and the arc length offset of the
    raw centerline's start on it (raw arc length + offset = arc length on the returned polyline, up to the
    smoothing)."""
    xy, starts = chains.chain(route.ids)
    s_k = float(starts[route.k])
    ext_xy, s_k2 = extended_straight(xy, s_k, before, float(starts[-1]) - s_k + after)
    if smoothing > 0:
        ext_xy = smooth_polyline(ext_xy, smoothing)
    return ext_xy, s_k2 - s_k


#: The widest lane half-width (m) a junction path takes vehicles in at (the circulating paths' tolerance,
#: :data:`cpt_predictor.data.cases.CIRCULATING_LATERAL_TOL_M`).
MAX_HALF_WIDTH = 4.0


def lanelet_width(lanelet) -> float:
    """The lanelet's widest width (m): left-to-right bound distance across its centerline points."""
    c = np.array([[p.x, p.y] for p in lanelet.centerline], dtype=float)
    widths = np.zeros(len(c))
    for bound in (lanelet.leftBound, lanelet.rightBound):
        b = np.array([[p.x, p.y] for p in bound], dtype=float)
        a, ab = b[:-1], np.diff(b, axis=0)
        t = np.clip(np.einsum("kij,ij->ki", c[:, None, :] - a[None], ab) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
        widths += np.min(np.linalg.norm(a[None] + t[..., None] * ab[None] - c[:, None, :], axis=2), axis=1)
    return float(widths.max())


def route_half_width(chains: RouteChains, route: Route) -> float:
    """Half the widest width of the route's lanelets up to the one after its rule lanelet (the approach and
    the way into the junction, where its conflicts are), at most :data:`MAX_HALF_WIDTH`."""
    return min(MAX_HALF_WIDTH, 0.5 * max(chains.width(i) for i in route.ids[:route.k + 2]))


def _projection_near(xy: NDArray, s_near: float, point: NDArray, window: float = 10.0) -> float:
    lo = max(0.0, s_near - window)
    part = ReferencePath(cut_polyline(xy, lo, s_near + window))
    return float(part.frenet(point)[0]) + lo


def map_stop_lines(lanelet_map) -> list[NDArray[np.float64]]:
    """Every line string of ``type=stop_line`` in the map, as (n, 2) arrays."""
    out = []
    for ls in lanelet_map.lineStringLayer:
        if "type" in ls.attributes and ls.attributes["type"] == "stop_line" and len(ls) >= 2:
            out.append(np.array([[p.x, p.y] for p in ls], dtype=float))
    return out


def stop_controlled(rule) -> bool:
    """Whether a RightOfWay rule refers to a stop sign (:data:`STOP_SIGN_SUBTYPES`)."""
    for ref in rule.parameters["refers"] if "refers" in rule.parameters else []:
        attrs = getattr(ref, "attributes", None)
        if attrs is not None and "subtype" in attrs and attrs["subtype"] in STOP_SIGN_SUBTYPES:
            return True
    return False


def _stop_on_path(path: ReferencePath, lines: Iterable[NDArray]) -> float | None:
    """The signed s of the line crossing ``path`` closest before its conflict point (within the limit), or None."""
    best = None
    for line in lines:
        crossing = line_crossing_s(path, line)
        if crossing is not None and -MAX_MAP_STOP_LINE_DIST <= crossing <= 0 and (best is None or crossing > best):
            best = crossing
    return best


def rule_conflicts(
    chains: RouteChains,
    rule,
    *,
    before_merging: float,
    before_circulating: float,
    after: float,
    search_ahead: float,
    merge_tolerance: float,
    merge_length: float,
) -> list[tuple[int, int, RouteConflict]]:
    """``(yield id, right-of-way id, conflict)`` of every route pair of one rule that meets (module docstring)."""
    margin = ROUTE_MARGIN
    topo = chains.topo
    out = []
    for y in sorted(rule.yieldLanelets(), key=lambda ll: ll.id):
        m_routes = routes_through(topo, y, before_merging + margin, search_ahead + after + margin)
        for r in sorted(rule.rightOfWayLanelets(), key=lambda ll: ll.id):
            c_routes = routes_through(topo, r, before_circulating + margin, search_ahead + after + margin)
            for m in m_routes:
                for c in c_routes:
                    rc = route_conflict(chains, m, c, search_ahead, merge_tolerance, merge_length)
                    if rc is not None:
                        out.append((y.id, r.id, rc))
    return out


#: Routes are built this much (m) longer than the coverage asked for (the smoothing shortens their ends).
ROUTE_MARGIN = 15.0


def junction_zones(
    topo: LaneletTopology,
    rules: Sequence,
    *,
    before_merging: float,
    before_circulating: float,
    after: float,
    search_ahead: float,
    merge_tolerance: float,
    merge_length: float,
    smoothing: float,
) -> dict[int, list[ConflictZone]]:
    """The zones of junction ``rules`` by rule id (see the module docstring).

    A conflict seen by an earlier rule (the same lanelets of both routes up to a conflict point
    within :data:`SAME_POINT`) is not repeated.  Zone ids: ``rule_<id>`` for a rule with one zone,
    ``rule_<id>_<yield>_<row>`` for a (yield, right-of-way) pair with one, else
    ``rule_<id>_<yield>_<row>_<n>`` (``n`` counts that pair's zones in route order).
    """
    opts = dict(before_merging=before_merging, before_circulating=before_circulating, after=after,
                search_ahead=search_ahead, merge_tolerance=merge_tolerance, merge_length=merge_length)
    stop_lines = map_stop_lines(topo.lanelet_map)
    chains = RouteChains(topo)
    polylines: dict = {}
    seen: dict[tuple, list[NDArray]] = {}
    out: dict[int, list[ConflictZone]] = {}
    for rule in rules:
        kept = []
        found = rule_conflicts(chains, rule, **opts)
        for y, r, rc in found:
            key = conflict_key(chains, rc)
            if any(np.linalg.norm(p - rc.point) < SAME_POINT for p in seen.get(key, [])):
                continue
            seen.setdefault(key, []).append(rc.point)
            kept.append((y, r, rc))
        per_pair: dict[tuple[int, int], int] = {}
        for y, r, _ in kept:
            per_pair[(y, r)] = per_pair.get((y, r), 0) + 1
        stop = rule.stopLine
        own_stop = None if stop is None else np.array([[p.x, p.y] for p in stop], dtype=float)
        zones = []
        count: dict[tuple[int, int], int] = {}
        for y, r, rc in kept:
            n = count.get((y, r), 0)
            count[(y, r)] = n + 1
            zid = (f"rule_{rule.id}" if len(kept) == 1 else f"rule_{rule.id}_{y}_{r}" if per_pair[(y, r)] == 1
                   else f"rule_{rule.id}_{y}_{r}_{n}")
            zones.append(_zone(chains, zid, int(rule.id), rc, own_stop, stop_lines, polylines, smoothing,
                               before_merging, before_circulating, after))
        if not found:
            warnings.warn(f"RightOfWay {rule.id}: no route through a yield lanelet meets a route through a "
                          f"right-of-way lanelet within {search_ahead} m; no zone", SceneWarning, stacklevel=3)
        out[int(rule.id)] = zones
    return out


def _zone(chains: RouteChains, zid: str, rule_id: int, rc: RouteConflict, own_stop: NDArray | None,
          stop_lines: Sequence[NDArray], polylines: dict, smoothing: float, before_merging: float,
          before_circulating: float, after: float) -> ConflictZone:
    """The zone of one route conflict: both routes' polylines (shared, :func:`route_polyline`) with its origin."""
    paths = []
    before = max(before_merging, before_circulating)  # one polyline per route, whatever its role
    for role, route, s_cp in (("merging", rc.merging, rc.s_merging),
                              ("circulating", rc.circulating, rc.s_circulating)):
        if route not in polylines:
            polylines[route] = (*route_polyline(chains, route, before + ROUTE_MARGIN, after + ROUTE_MARGIN,
                                                smoothing), route_half_width(chains, route))
        xy, offset, half_width = polylines[route]
        s0 = _projection_near(xy, s_cp + offset, rc.point)
        paths.append(ReferencePath(xy, s_origin=s0, name=path_key(zid, role), lanelet_ids=route.ids,
                                   half_width=half_width))
    merging, circulating = paths
    stop_s = None
    if own_stop is not None:
        s_stop = stop_line_position(merging, own_stop)
        stop_s = s_stop if s_stop <= 0 else None
    if stop_s is None:
        stop_s = _stop_on_path(merging, stop_lines)
    return ConflictZone(id=zid, merging=merging, circulating=circulating, point=rc.point, stop_line_s=stop_s,
                        rule_id=rule_id, kind="junction")


def junction_rules(topo: LaneletTopology, rules: Iterable) -> list:
    """The RightOfWay rules that are not at a roundabout (no yield or right-of-way lanelet on a ring)."""
    out = []
    for rule in rules:
        ids = [ll.id for ll in rule.yieldLanelets()] + [ll.id for ll in rule.rightOfWayLanelets()]
        if ids and not any(i in topo.ring for i in ids):
            out.append(rule)
    return out


def map_kind(lanelet_map) -> str:
    """``"junction"`` if no RightOfWay rule of the map touches a ring, ``"roundabout"`` if every one does (or
    there are none), else ``"mixed"``: which shipped model a map's zones get without one chosen."""
    topo = LaneletTopology(lanelet_map)
    rules = [r for r in right_of_way_rules(lanelet_map) if r.yieldLanelets() and r.rightOfWayLanelets()]
    away = len(junction_rules(topo, rules))
    return "roundabout" if away == 0 else "junction" if away == len(rules) else "mixed"


def shared_geometry(path: ReferencePath) -> str:
    """A key equal for paths with the same polyline (whatever their origin): the assignment can be shared."""
    return hashlib.blake2b(np.ascontiguousarray(path.xy).tobytes(), digest_size=12).hexdigest()


def right_of_way_rules(lanelet_map) -> list:
    """The map's RightOfWay regulatory elements, by id."""
    return sorted((r for r in lanelet_map.regulatoryElementLayer if isinstance(r, lanelet2.core.RightOfWay)),
                  key=lambda r: r.id)
