"""Who reaches a RightOfWay conflict point first, from the map's lanelets and the tracks alone.

An independent check of the predictions, like an outside harness would label a recording: it uses
neither the scene's conflict zones nor the path assignment.

* Every vehicle is matched to the lanelet route of the map it follows best
  (:func:`match_routes`: the route whose centerline most of its samples lie within
  :data:`ROUTE_LATERAL_M` of and head along, within :data:`ROUTE_HEADING_RAD`); its progress is its
  arc length along that route.
* For each RightOfWay rule, a vehicle whose route passes one of the rule's yield lanelets (the target
  T, seen on its route by the end of that lanelet) and a vehicle whose route passes one of its
  right-of-way lanelets (I) meet where the two routes' centerlines first cross or run together from
  those lanelets on (:func:`~cpt_predictor.scene.conflict_geometry.first_conflict`): the conflict
  point.  Each passes it when its progress reaches it, on its route.
* A pair whose two passages are at most ``max_gap_s`` apart is labelled: *pass* if T is first.  Its
  frames are every sample of T before the first passage at which both vehicles have the whole trailing
  window (``window`` samples, 100 ms apart; no range limit).  A pair labelled by several rules keeps
  the earliest first passage.
* ``pairing="each_side"`` keeps, per target and right-of-way lanelet of a rule, only the interacting
  vehicle passing last before the target and the one passing first after it (the two gaps it judged,
  as :mod:`cpt_predictor.data.cases`' default pairing); ``"all"`` (default) keeps every one.

The frames carry each vehicle's distance to the conflict point along its route, so that a score can
be restricted to the predictor's pair ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import lanelet2
import numpy as np
from numpy.typing import NDArray

from cpt_predictor.data.map_check import lanelet_routes
from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.pair.window import DT_MS, WINDOW
from cpt_predictor.scene.conflict_geometry import first_conflict
from cpt_predictor.scene.lanelet_paths import LaneletTopology, chain_and_starts

#: A sample follows a route within this distance (m) of its centerline ...
ROUTE_LATERAL_M = 2.0
#: ... heading along it within this angle.
ROUTE_HEADING_RAD = math.radians(45.0)
#: Routes are sampled this densely (m).
ROUTE_STEP_M = 0.5
#: The two passages of a labelled pair are at most this far apart (s).
MAX_GAP_S = 6.0
#: The conflict point is looked for up to this far (m) along each route from the rule's lanelet.
SEARCH_M = 80.0
#: A track needs this many samples on its route to be matched.
MIN_MATCHED = 10


class _Route:
    """A lanelet route, densely sampled, with a KD-tree of its samples."""

    def __init__(self, topo: LaneletTopology, ids: tuple[int, ...]) -> None:
        from scipy.spatial import cKDTree

        layer = topo.lanelet_map.laneletLayer
        xy, starts = chain_and_starts([layer.get(i) for i in ids], gap_tolerance=math.inf)
        arclen = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
        n = max(2, int(arclen[-1] / ROUTE_STEP_M) + 1)
        self.ids = ids
        self.q = np.linspace(0.0, float(arclen[-1]), n)
        self.xy = np.column_stack([np.interp(self.q, arclen, xy[:, 0]), np.interp(self.q, arclen, xy[:, 1])])
        d = np.gradient(self.xy, axis=0)
        self.heading = np.arctan2(d[:, 1], d[:, 0])
        self.starts = {i: float(starts[k]) for k, i in enumerate(ids)}
        self.ends = {i: float(starts[k + 1]) for k, i in enumerate(ids)}
        self.tree = cKDTree(self.xy)

    def match(self, xy: NDArray, heading: NDArray) -> tuple[NDArray[np.bool_], NDArray, NDArray]:
        """(on, s, distance) of points on this route."""
        dist, k = self.tree.query(xy)
        dh = np.abs((heading - self.heading[k] + np.pi) % (2 * np.pi) - np.pi)
        return (dist <= ROUTE_LATERAL_M) & (dh <= ROUTE_HEADING_RAD), self.q[k], dist


@dataclass(eq=False)
class RouteMatch:
    """One vehicle on its best route: per sample, on the route, and its arc length along it."""

    route: int
    t_ms: NDArray[np.int64]
    on: NDArray[np.bool_]
    s: NDArray[np.float64]

    def passage_ms(self, s_cp: float) -> float | None:
        """When (ms, interpolated) its progress first reaches ``s_cp`` while on the route, or None."""
        s, on, t = self.s, self.on, self.t_ms
        k = np.flatnonzero(on[:-1] & on[1:] & (s[:-1] < s_cp) & (s[1:] >= s_cp) & (np.diff(t) <= 3 * DT_MS))
        if not k.size:
            return None
        i = int(k[0])
        f = (s_cp - s[i]) / max(s[i + 1] - s[i], 1e-9)
        return float(t[i] + f * (t[i + 1] - t[i]))

    def seen_by(self, s: float) -> bool:
        """Whether the vehicle is seen on its route at or before arc length ``s``."""
        return bool(self.on.any() and np.min(self.s[self.on]) <= s)


def match_routes(routes: list[_Route], tracks: TrackTable) -> dict[int, RouteMatch]:
    """Per track id: the route most of its samples follow (ties: the smaller mean distance); tracks with fewer
    than :data:`MIN_MATCHED` samples on any route are left out."""
    out = {}
    for tid, tr in tracks.iter_tracks():
        xy = np.column_stack([tr.x, tr.y])
        best = None
        for k, route in enumerate(routes):
            on, s, dist = route.match(xy, tr.psi_rad)
            n_on = int(on.sum())
            score = (n_on, -float(dist[on].mean()) if n_on else 0.0)
            if best is None or score > best[0]:
                best = (score, k, on, s)
        if best is not None and best[0][0] >= MIN_MATCHED:
            out[int(tid)] = RouteMatch(best[1], tr.timestamp_ms.astype(np.int64), best[2], best[3])
    return out


@dataclass(eq=False)
class ConflictLabels:
    """Labelled frames of one recording (arrays over frames) and its labelled pairs."""

    file: str
    t_ms: NDArray[np.int64]
    target_id: NDArray[np.int64]
    interacting_id: NDArray[np.int64]
    label_pass: NDArray[np.bool_]
    #: seconds from the frame to the first passage (> 0)
    time_to_first_s: NDArray[np.float64]
    #: each vehicle's distance (m) to the conflict point along its route at the frame
    dist_target_m: NDArray[np.float64]
    dist_interacting_m: NDArray[np.float64]
    rule_id: NDArray[np.int64]
    #: "crossing", or "merge" where the two routes share a lanelet past the conflict point
    kind: NDArray[np.str_]
    n_pairs: int
    #: when (ms) each vehicle of the frame's pair passes the conflict point
    passage_target_ms: NDArray[np.float64] | None = None
    passage_interacting_ms: NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return int(self.t_ms.shape[0])


def conflict_labels(lanelet_map, tracks: TrackTable, file: str = "", max_gap_s: float = MAX_GAP_S,
                    window: int = WINDOW, pairing: str = "all") -> ConflictLabels:
    """The labelled frames of ``tracks`` on ``lanelet_map`` (see the module docstring)."""
    topo = LaneletTopology(lanelet_map)
    route_ids = lanelet_routes(topo)
    routes = [_Route(topo, r) for r in route_ids]
    matched = match_routes(routes, tracks)
    rules = sorted((r for r in lanelet_map.regulatoryElementLayer if isinstance(r, lanelet2.core.RightOfWay)),
                   key=lambda r: r.id)
    meets: dict[tuple[int, int, int, int], tuple[float, float] | None] = {}
    pairs: dict[tuple[int, int], tuple[float, float, int, str, tuple[float, float], int]] = {}
    for rule in rules:
        for y in rule.yieldLanelets():
            targets = [t for t, m in matched.items() if y.id in routes[m.route].ids
                       and m.seen_by(routes[m.route].ends[y.id])]
            for r in rule.rightOfWayLanelets():
                others = [t for t, m in matched.items() if r.id in routes[m.route].ids
                          and m.seen_by(routes[m.route].ends[r.id])]
                for T in targets:
                    mT = matched[T]
                    for I in others:
                        mI = matched[I]
                        if I == T or mT.t_ms[-1] < mI.t_ms[0] - 1000 * max_gap_s \
                                or mI.t_ms[-1] < mT.t_ms[0] - 1000 * max_gap_s:
                            continue
                        key = (mT.route, y.id, mI.route, r.id)
                        if key not in meets:
                            meets[key] = _meeting(routes[mT.route], y.id, routes[mI.route], r.id)
                        meet = meets[key]
                        if meet is None:
                            continue
                        tT, tI = mT.passage_ms(meet[0]), mI.passage_ms(meet[1])
                        if tT is None or tI is None or abs(tT - tI) > 1000.0 * max_gap_s:
                            continue
                        ids_T, ids_I = routes[mT.route].ids, routes[mI.route].ids
                        kind = "merge" if set(ids_T[ids_T.index(y.id):]) & set(ids_I[ids_I.index(r.id):]) \
                            else "crossing"
                        held = pairs.get((T, I))
                        if held is None or min(tT, tI) < min(held[0], held[1]):
                            pairs[(T, I)] = (tT, tI, int(rule.id), kind, meet, r.id)
    if pairing == "each_side":
        pairs = _each_side(pairs)
    cols: dict[str, list] = {k: [] for k in ("t", "T", "I", "lab", "tt", "dT", "dI", "rule", "kind", "pT", "pI")}
    for (T, I), (tT, tI, rule_id, kind, meet, _) in pairs.items():
        mT, mI = matched[T], matched[I]
        t_first = min(tT, tI)
        common = np.intersect1d(mT.t_ms, mI.t_ms)
        # frames: samples before the first passage with the whole window of both
        ok = common[(common < t_first)]
        have = set(common.tolist())
        ok = [t for t in ok.tolist() if all((t - DT_MS * j) in have for j in range(window))]
        if not ok:
            continue
        ok_a = np.array(ok, dtype=np.int64)
        iT = np.searchsorted(mT.t_ms, ok_a)
        iI = np.searchsorted(mI.t_ms, ok_a)
        n = len(ok_a)
        cols["t"].append(ok_a)
        cols["T"].append(np.full(n, T))
        cols["I"].append(np.full(n, I))
        cols["lab"].append(np.full(n, tT < tI))
        cols["tt"].append((t_first - ok_a) / 1000.0)
        cols["dT"].append(meet[0] - mT.s[iT])
        cols["dI"].append(meet[1] - mI.s[iI])
        cols["rule"].append(np.full(n, rule_id))
        cols["kind"].append(np.full(n, kind))
        cols["pT"].append(np.full(n, tT))
        cols["pI"].append(np.full(n, tI))

    def cat(name: str, dtype) -> NDArray:
        return np.concatenate(cols[name]).astype(dtype) if cols[name] else np.zeros(0, dtype)

    return ConflictLabels(file=file, t_ms=cat("t", np.int64), target_id=cat("T", np.int64),
                          interacting_id=cat("I", np.int64), label_pass=cat("lab", bool),
                          time_to_first_s=cat("tt", float), dist_target_m=cat("dT", float),
                          dist_interacting_m=cat("dI", float), rule_id=cat("rule", np.int64),
                          kind=cat("kind", str), n_pairs=len(pairs), passage_target_ms=cat("pT", float),
                          passage_interacting_ms=cat("pI", float))


def _each_side(pairs: dict) -> dict:
    """Of the interacting vehicles of a target on one right-of-way lanelet of one rule, the last to pass its
    conflict point before the target passes its own and the first after (the two gaps the target judged, as
    :mod:`cpt_predictor.data.cases`' ``each_side`` pairing)."""
    sides: dict[tuple, tuple[float, tuple[int, int]]] = {}
    for (T, I), (tT, tI, rule_id, _, _, r) in pairs.items():
        key = (T, rule_id, r, tI < tT)
        gap = abs(tT - tI)
        if key not in sides or gap < sides[key][0]:
            sides[key] = (gap, (T, I))
    keep = {pair for _, pair in sides.values()}
    return {pair: v for pair, v in pairs.items() if pair in keep}


def _meeting(rT: _Route, y: int, rI: _Route, r: int) -> tuple[float, float] | None:
    """Arc lengths (along each route) of the first meeting of route ``rT`` from lanelet ``y`` on with route
    ``rI`` from lanelet ``r`` on (up to :data:`SEARCH_M`), or None."""
    in_a = (rT.q >= rT.starts[y] + 0.5) & (rT.q <= rT.starts[y] + SEARCH_M)
    in_b = (rI.q >= rI.starts[r] + 0.5) & (rI.q <= rI.starts[r] + SEARCH_M)
    if in_a.sum() < 2 or in_b.sum() < 2:
        return None
    geo = first_conflict(rT.xy[in_a], [(rI.xy[in_b], 0.0)], merge_tolerance=0.5, merge_length=2.0)
    if geo is None:
        return None
    return float(rT.q[in_a][0]) + geo.s_merging, float(rI.q[in_b][0]) + geo.s_circulating
