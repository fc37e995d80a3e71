"""Map diagnostics: the conflict zones of a map checked with synthetic vehicles along every lanelet route.

Every route of the routing graph (from each lanelet without predecessor, along successors, to each
lanelet without successor; no lanelet twice) is driven by a synthetic vehicle along its centerline at
constant speed (10 Hz), and assigned to every zone's merging and circulating path with the tolerances
the case extraction uses (:meth:`cpt_predictor.data.cases.CaseParams.assignment`).  An *approach* is
the data module's (:func:`cpt_predictor.data.cases.approaches`): a run on the path that reaches the
conflict point after starting at least ``MIN_APPROACH_M`` before it.

:func:`check_map` reports, per zone, its geometry and the routes that approach it as target
(merging path) or interacting vehicle (circulating path), and flags:

* ring entries (a lanelet off the ring whose successor is on it) that no zone's merging path
  covers, and entry routes that approach no zone as target; at a junction (rules away from a ring,
  :mod:`cpt_predictor.scene.junction_zones`), every route through a yield lanelet that approaches no
  zone as target;
* zones no route approaches as target or as interacting vehicle;
* degenerate zones (merging and circulating paths on the same lanelets before the conflict point);
* stop lines that are missing or implausible (past the conflict point, or far before it), and
  merging paths that the map covers less than ``MIN_APPROACH_M`` before the conflict point.

``python scripts/check_map_zones.py MAP.osm`` prints the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cpt_predictor.data.cases import MIN_APPROACH_M, CaseParams, PathTrack, approaches
from cpt_predictor.pair.window import DT_MS
from cpt_predictor.scene.assignment import assign_along_track
from cpt_predictor.scene.conflicts import ROLES
from cpt_predictor.scene.junction_zones import junction_rules, right_of_way_rules
from cpt_predictor.scene.lanelet_paths import LaneletTopology, chain_xy
from cpt_predictor.scene.map_zones import conflicts_from_map

#: Speed (m/s) of the synthetic vehicles (sampled every :data:`~cpt_predictor.pair.window.DT_MS`).
SYNTHETIC_SPEED = 8.0
#: Bounds of the route enumeration.
MAX_ROUTE_LANELETS = 40
MAX_ROUTES = 20000
#: :func:`expected_routes`: a route must start this far (m) before the conflict point to be expected to
#: approach it (a little more than the data module's MIN_APPROACH_M: the assignment needs a few samples).
EXPECTED_MIN_BEFORE = 15.0
#: A stop line this far (m) or more before the conflict point is flagged as implausible.
MAX_STOP_LINE_DIST = 25.0


@dataclass
class RouteHit:
    """One approach of a route's synthetic vehicle to a zone's conflict point along one path."""

    route: int
    zone_id: str
    role: str
    s_start: float  # s (m, < 0) where the approach starts (first on-path sample)


@dataclass
class MapReport:
    """What :func:`check_map` found (see the module docstring)."""

    source: str
    zones: list
    ring: frozenset[int]
    entries: list[int]  # ring-entry lanelets
    routes: list[tuple[int, ...]]
    hits: list[RouteHit]
    map_before: dict[str, float]  # zone id -> metres of the merging path the map covers before the CP
    problems: list[str] = field(default_factory=list)
    junction_yields: list[int] = field(default_factory=list)  # yield lanelets of rules away from a ring

    def hits_of(self, route: int, role: str | None = None) -> list[RouteHit]:
        """The approaches of one route (of one role)."""
        return [h for h in self.hits if h.route == route and (role is None or h.role == role)]

    def routes_through(self, lanelet_id: int) -> list[int]:
        """Indices of the routes that pass ``lanelet_id``."""
        return [k for k, r in enumerate(self.routes) if lanelet_id in r]


def ring_entries(topo: LaneletTopology) -> list[int]:
    """Lanelets off the ring whose successor is on it (sorted ids)."""
    out = []
    for ll in topo.lanelet_map.laneletLayer:
        if ll.id not in topo.ring and any(n.id in topo.ring for n in topo.following(ll)):
            out.append(ll.id)
    return sorted(out)


def lanelet_routes(topo: LaneletTopology, max_lanelets: int = MAX_ROUTE_LANELETS,
                   max_routes: int = MAX_ROUTES) -> list[tuple[int, ...]]:
    """Every route from a lanelet without predecessor to one without successor (no lanelet twice).

    Routes that reach ``max_lanelets`` or revisit their only successor end there.  Raises if more
    than ``max_routes`` routes exist.
    """
    layer = topo.lanelet_map.laneletLayer
    sources = sorted(ll.id for ll in layer if not topo.previous(ll))
    out: list[tuple[int, ...]] = []
    for src in sources:
        stack = [(src,)]
        while stack:
            route = stack.pop()
            nxt = [n.id for n in topo.following(layer.get(route[-1])) if n.id not in route]
            if not nxt or len(route) >= max_lanelets:
                out.append(route)
                if len(out) > max_routes:
                    raise RuntimeError(f"more than {max_routes} lanelet routes")
                continue
            stack.extend(route + (n,) for n in sorted(nxt, reverse=True))
    return sorted(out)


def drive(xy: NDArray, speed: float = SYNTHETIC_SPEED,
          dt_ms: int = DT_MS) -> tuple[NDArray, NDArray, NDArray]:
    """(t_ms, xy, heading) of a vehicle driving the polyline ``xy`` at constant ``speed``."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    xy = xy[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    step = speed * dt_ms / 1000.0
    q = np.arange(0.0, s[-1], step)
    pts = np.stack([np.interp(q, s, xy[:, 0]), np.interp(q, s, xy[:, 1])], axis=1)
    # heading of the segment each sample lies on
    k = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(xy) - 2)
    d = xy[k + 1] - xy[k]
    heading = np.arctan2(d[:, 1], d[:, 0])
    t = (np.arange(len(q)) * dt_ms).astype(np.int64)
    return t, pts, heading


def route_xy(topo: LaneletTopology, route: tuple[int, ...], lead_in: float = 0.0) -> NDArray:
    """Concatenated centerline of a route (gaps between lanelets are bridged by a straight line).

    With ``lead_in`` > 0 the route starts that far (m) before its first lanelet, on a straight line along
    the chord of the first lanelet's centerline (vehicles recorded before the map's lanelets begin).
    """
    layer = topo.lanelet_map.laneletLayer
    xy = chain_xy([layer.get(i) for i in route], gap_tolerance=math.inf)
    if lead_in > 0:
        c = topo._xy[route[0]]
        u = c[-1] - c[0]
        u = u / np.linalg.norm(u)
        xy = np.vstack([xy[0] - lead_in * u, xy])
    return xy


def approaches_of(path, t: NDArray, xy: NDArray, heading: NDArray, role: str, params=None) -> list[float]:
    """Start s of each approach of one synthetic vehicle to ``path``'s conflict point (the data module's rules)."""
    params = params or CaseParams()
    on, s, d = assign_along_track(path, xy, heading, params.assignment(role))
    if not on.any():
        return []
    pt = PathTrack(0, t, on, s, d, np.full(len(t), SYNTHETIC_SPEED))
    dist = params.max_target_dist_m if role == "merging" else params.max_interacting_dist_m
    return [float(pt.s[a.start]) for a in approaches(pt, dist, params, None, "target")]


def _map_coverage_before(topo: LaneletTopology, zone) -> float:
    """Metres of the merging path before its conflict point that lie on map lanelets (not the extension)."""
    if not zone.merging.lanelet_ids:
        return 0.0
    first = topo.lanelet_map.laneletLayer.get(zone.merging.lanelet_ids[0])
    c = topo._xy[first.id]
    return float(-zone.merging.frenet(c[0])[0])


def check_map(lanelet_map, zones=None, source: str = "", params=None, lead_in: float = 0.0) -> MapReport:
    """Zones of ``lanelet_map`` (default: :func:`conflicts_from_map`) checked with synthetic vehicles.

    ``params``: :class:`cpt_predictor.data.cases.CaseParams` (tolerances); ``lead_in``: see :func:`route_xy`.
    """
    topo = LaneletTopology(lanelet_map)
    if zones is None:
        zones = conflicts_from_map(lanelet_map)
    zones = list(zones)
    entries = ring_entries(topo)
    routes = lanelet_routes(topo)
    hits: list[RouteHit] = []
    for k, route in enumerate(routes):
        t, xy, heading = drive(route_xy(topo, route, lead_in))
        if len(t) < 2:
            continue
        for z in zones:
            for role in ROLES:
                path = z.path(role)
                # cheap reject: the route never comes near the path
                lo, hi = path.xy.min(axis=0) - 10.0, path.xy.max(axis=0) + 10.0
                if not np.any(np.all((xy >= lo) & (xy <= hi), axis=1)):
                    continue
                for s0 in approaches_of(path, t, xy, heading, role, params):
                    hits.append(RouteHit(k, z.id, role, s0))
    map_before = {z.id: _map_coverage_before(topo, z) for z in zones}
    rep = MapReport(source, zones, topo.ring, entries, routes, hits, map_before)
    p = rep.problems
    for e in entries:
        for k in rep.routes_through(e):
            if not rep.hits_of(k, "merging"):
                p.append(f"ring entry lanelet {e}: route {k} {routes[k]} approaches no zone as target")
                break
    rep.junction_yields = sorted({y.id for rule in junction_rules(topo, right_of_way_rules(lanelet_map))
                                  for y in rule.yieldLanelets()})
    for y in rep.junction_yields:
        for k in rep.routes_through(y):
            if not rep.hits_of(k, "merging"):
                p.append(f"junction yield lanelet {y}: route {k} {routes[k]} approaches no zone as target")
    before_cp = {z.id: {role: _lanelets_before_cp(topo, z.path(role)) for role in ROLES}
                 for z in zones}
    by_id = {z.id: z for z in zones}
    for h in hits:
        lanes = set(routes[h.route])
        ok = bool(before_cp[h.zone_id][h.role] & lanes)
        if h.role == "circulating" and not ok:
            # a multi-lane ring (DR_CHN_Roundabout_LN): the circulating tolerance takes in the adjacent lanes
            ok = any(i in topo.ring and _beside_before_cp(topo, by_id[h.zone_id].circulating, i) for i in lanes)
        if not ok:
            p.append(f"route {h.route} {routes[h.route]} approaches zone {h.zone_id} as "
                     f"{'target' if h.role == 'merging' else 'interacting vehicle'} from s = {h.s_start:.1f} but "
                     f"drives none of the lanelets of its {h.role} path before the conflict point")
    for z in zones:
        for role in ROLES:
            for k in expected_routes(topo, z, role, routes, lead_in):
                if not any(h.route == k and h.zone_id == z.id and h.role == role for h in hits):
                    p.append(f"route {k} {routes[k]} drives zone {z.id}'s {role} lanelets through the conflict point "
                             f"but does not approach it as {'target' if role == 'merging' else 'interacting vehicle'}")
        if not any(h.zone_id == z.id and h.role == "merging" for h in hits):
            p.append(f"zone {z.id}: no route approaches its merging path")
        if not any(h.zone_id == z.id and h.role == "circulating" for h in hits):
            p.append(f"zone {z.id}: no route approaches its circulating path")
        m_ids = set(z.merging.lanelet_ids)
        c_ids = set(z.circulating.lanelet_ids)
        before = _lanelets_before_cp(topo, z.merging) & _lanelets_before_cp(topo, z.circulating)
        if before:
            p.append(f"zone {z.id}: merging and circulating paths share lanelets {sorted(before)} before the "
                     "conflict point (degenerate zone)")
        if not m_ids or not c_ids:
            p.append(f"zone {z.id}: a path has no lanelets")
        if z.stop_line_s is None:
            p.append(f"zone {z.id}: no stop line position")
        elif z.stop_line_s < -MAX_STOP_LINE_DIST:
            p.append(f"zone {z.id}: stop line {-z.stop_line_s:.1f} m before the conflict point")
        if map_before[z.id] < MIN_APPROACH_M:
            p.append(f"zone {z.id}: the map covers only {map_before[z.id]:.1f} m of the merging path before the "
                     "conflict point")
        if z.stop_line_s is not None and map_before[z.id] < -z.stop_line_s:
            p.append(f"zone {z.id}: the merging path's lanelets start after the stop line")
    return rep


def expected_routes(topo: LaneletTopology, zone, role: str, routes: list[tuple[int, ...]], lead_in: float = 0.0,
                    min_before: float = EXPECTED_MIN_BEFORE) -> list[int]:
    """Routes that drive ``zone``'s ``role`` path through its conflict point, from at least ``min_before`` m before.

    That is: the route has the path's last lanelet starting before the conflict point followed by the path's
    next lanelet, and its run of the path's lanelets up to that point (with ``lead_in`` if the run starts at
    the route's and the path's first lanelet) starts ``min_before`` m or more before the point.
    """
    path = zone.path(role)
    ids = list(path.lanelet_ids)
    before = [i for i in ids if float(path.frenet(topo._xy[i][0])[0]) < -1.0]
    if not before:
        return []
    last = before[-1]
    k = ids.index(last)
    nxt = ids[k + 1] if k + 1 < len(ids) else None
    out = []
    for n, r in enumerate(routes):
        if last not in r:
            continue
        j = r.index(last)
        if nxt is not None and (j + 1 >= len(r) or r[j + 1] != nxt):
            continue
        i = j  # the route's run of the path's lanelets up to the conflict point
        while i > 0 and r[i - 1] in ids:
            i -= 1
        s_start = float(path.frenet(topo._xy[r[i]][0])[0])
        if i == 0 and ids[0] == r[0]:
            s_start -= lead_in  # the lead-in runs along the path's straight extension
        if s_start <= -min_before:
            out.append(n)
    return out


def _beside_before_cp(topo: LaneletTopology, path, lanelet_id: int, width: float = 8.0) -> bool:
    """Whether the middle of a lanelet's centerline lies beside ``path`` (within ``width``) before its CP."""
    c = topo._xy[lanelet_id]
    mid = c[len(c) // 2]
    s, d = path.frenet(mid)
    return bool(np.isfinite(s) and s < -1.0 and abs(d) <= width and s >= path.s_start)


def _lanelets_before_cp(topo: LaneletTopology, path) -> set[int]:
    """Lanelets of ``path`` whose centerline starts more than 1 m before its conflict point."""
    out = set()
    for i in path.lanelet_ids:
        c = topo._xy[i]
        if float(path.frenet(c[0])[0]) < -1.0:
            out.add(i)
    return out


def format_report(rep: MapReport) -> str:
    """A human-readable report."""
    lines = [f"map {rep.source}: {len(rep.zones)} zones, {len(rep.entries)} ring entries {rep.entries}, "
             f"{len(rep.ring)} ring lanelets, {len(rep.routes)} routes"]
    if rep.junction_yields:
        lines.append(f"  junction yield lanelets {rep.junction_yields}: every route through them paired with every "
                     "route through the rule's right-of-way lanelets (scene.junction_zones)")
    for z in rep.zones:
        cov = z.coverage()
        stop = "none" if z.stop_line_s is None else f"{z.stop_line_s:.2f}"
        lines.append(f"  zone {z.id}: cp ({z.point[0]:.1f}, {z.point[1]:.1f}) stop_line_s {stop} "
                     f"merging [-{cov['merging_before']:.0f}, {cov['merging_after']:.0f}] "
                     f"(map {rep.map_before[z.id]:.1f} m before) lanelets {list(z.merging.lanelet_ids)}; "
                     f"circulating [-{cov['circulating_before']:.0f}, {cov['circulating_after']:.0f}] "
                     f"lanelets {list(z.circulating.lanelet_ids)}")
        for role in ROLES:
            hs = [h for h in rep.hits if h.zone_id == z.id and h.role == role]
            starts = sorted({round(h.s_start) for h in hs})
            lines.append(f"    {role}: {len({h.route for h in hs})} routes, approach starts at s = {starts}")
    lines.append("  routes:")
    for k, r in enumerate(rep.routes):
        hs = rep.hits_of(k)
        desc = ", ".join(f"{'T' if h.role == 'merging' else 'I'}@{h.zone_id}({h.s_start:.0f})" for h in hs) or "-"
        lines.append(f"    {k}: {list(r)}: {desc}")
    lines.append(f"  problems ({len(rep.problems)}):")
    lines.extend(f"    {m}" for m in rep.problems)
    return "\n".join(lines)

