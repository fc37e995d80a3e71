"""Reference paths from Lanelet2 lanelets: centerline chains through the routing graph.

Where a lanelet has several predecessors or successors the chains are chosen by these rules
(tie-breaks in order):

* the **ring** of a roundabout is recognised as the lanelets on a cycle of the routing graph (strongly
  connected components); a chain keeps to the ring if it is on it, and keeps off it if it is not
  (so a circulating path follows the ring backwards and a merging path follows its approach road);
* a circulating path going backwards never leaves the ring once on it (it ends where the ring is used up:
  on a small ring the paths would otherwise run round it and out along an entry, even the zone's own);
* a circulating path going backwards avoids **entry** lanelets (yield lanelets of any RightOfWay rule
  and the lanelets reachable from them only), which matters for merges outside roundabouts;
* otherwise the smallest heading change at the junction wins, then the smallest lanelet id.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence

import lanelet2
import numpy as np
from lanelet2.routing import RoutingGraph
from lanelet2.traffic_rules import Locations, Participants
from numpy.typing import NDArray

from cpt_predictor.scene.conflicts import (
    ConflictZone,
    SceneWarning,
    first_conflict,
    path_key,
    stop_line_position,
)
from cpt_predictor.scene.polylines import cut_polyline, extended_straight, smoothed_for_projection
from cpt_predictor.scene.reference_path import ReferencePath, wrap_angle

#: Extra length (m) of the chains built before smoothing, so that the smoothed paths keep their coverage.
SMOOTHING_MARGIN = 15.0
#: The part of a circulating path before its conflict point keeps this far (m) from its part past it
#: (:func:`self_overlap_cut`; vehicles on a small ring would otherwise project onto both).
SELF_OVERLAP_CLEARANCE = 8.0
#: Consecutive lanelets whose centerlines are farther apart than this (m) do not form a chain.
CHAIN_GAP_TOLERANCE = 0.5


class LaneletPathError(ValueError):
    """A lanelet sequence does not form a path (unknown id, gap between centerlines, ...)."""


def _warn(message: str) -> None:
    """A :class:`SceneWarning` attributed to the caller of the function that calls this."""
    warnings.warn(message, SceneWarning, stacklevel=3)


def centerline_xy(lanelet) -> NDArray[np.float64]:
    """(n, 2) centerline of a lanelet."""
    return np.array([[p.x, p.y] for p in lanelet.centerline], dtype=float)


def lanelets_by_id(lanelet_map, ids: Iterable[int]) -> list:
    """The lanelets with ``ids`` (in that order); :class:`LaneletPathError` names an unknown id."""
    out = []
    layer = lanelet_map.laneletLayer
    for i in ids:
        if not layer.exists(int(i)):
            raise LaneletPathError(f"no lanelet with id {i} in the map")
        out.append(layer.get(int(i)))
    return out


def chain_xy(lanelets: Sequence, gap_tolerance: float = CHAIN_GAP_TOLERANCE) -> NDArray[np.float64]:
    """Concatenated centerlines of consecutive lanelets; raises if one does not start where the last ends."""
    return _chain(lanelets, gap_tolerance)[0]


def _chain(lanelets: Sequence, gap_tolerance: float = CHAIN_GAP_TOLERANCE) -> tuple[NDArray, NDArray]:
    """(xy, start_s): the concatenated centerline and the arc length at which each lanelet starts."""
    if not lanelets:
        raise LaneletPathError("empty lanelet sequence")
    parts = []
    prev = None
    for ll in lanelets:
        c = centerline_xy(ll)
        if prev is not None:
            gap = float(np.linalg.norm(c[0] - parts[-1][-1]))
            if gap > gap_tolerance:
                raise LaneletPathError(
                    f"lanelet {ll.id} does not continue lanelet {prev.id}: its centerline starts {gap:.2f} m from "
                    f"where {prev.id}'s ends (tolerance {gap_tolerance} m)"
                )
            if gap <= 1e-9:
                c = c[1:]
        parts.append(c)
        prev = ll
    xy = np.concatenate(parts)
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    arclen = np.concatenate([[0.0], np.cumsum(seg)])
    counts = np.cumsum([0] + [len(p) for p in parts])
    # lanelet k starts at vertex counts[k] (or at the previous lanelet's last vertex when it was dropped)
    starts = [0.0]
    for k in range(1, len(parts)):
        dropped = len(parts[k]) < len(centerline_xy(lanelets[k]))
        starts.append(float(arclen[counts[k] - 1] if dropped else arclen[counts[k]]))
    return xy, np.array(starts + [float(arclen[-1])])


class LaneletTopology:
    """Routing graph of a map plus the ring / entry classification used to choose chains."""

    def __init__(self, lanelet_map) -> None:
        self.lanelet_map = lanelet_map
        rules = lanelet2.traffic_rules.create(Locations.Germany, Participants.Vehicle)
        self.graph = RoutingGraph(lanelet_map, rules)
        self._following: dict[int, list] = {}
        self._previous: dict[int, list] = {}
        self._length: dict[int, float] = {}
        self._xy: dict[int, NDArray] = {}
        lanelets = sorted(lanelet_map.laneletLayer, key=lambda ll: ll.id)
        for ll in lanelets:
            self._following[ll.id] = sorted(self.graph.following(ll), key=lambda x: x.id)
            self._previous[ll.id] = sorted(self.graph.previous(ll), key=lambda x: x.id)
            self._xy[ll.id] = centerline_xy(ll)
            self._length[ll.id] = float(np.sum(np.linalg.norm(np.diff(self._xy[ll.id], axis=0), axis=1)))
        self.ring = _ring_ids(self._following)
        yields = set()
        for reg in lanelet_map.regulatoryElementLayer:
            if isinstance(reg, lanelet2.core.RightOfWay):
                yields.update(ll.id for ll in reg.yieldLanelets())
        self.entry = _entry_ids(yields, self._following, self._previous)

    def length(self, lanelet) -> float:
        """Centerline length (m)."""
        return self._length[lanelet.id]

    def following(self, lanelet) -> list:
        """Successors in the routing graph (sorted by id)."""
        return self._following[lanelet.id]

    def previous(self, lanelet) -> list:
        """Predecessors in the routing graph (sorted by id)."""
        return self._previous[lanelet.id]

    def junction_turn(self, first, second) -> float:
        """|heading change| (rad) from the end of ``first`` to the start of ``second``."""
        a, b = self._xy[first.id], self._xy[second.id]
        h0 = np.arctan2(*(a[-1] - a[-2])[::-1])
        h1 = np.arctan2(*(b[1] - b[0])[::-1])
        return float(abs(wrap_angle(h1 - h0)))

    def ranked_previous(self, lanelet, circulating: bool) -> list:
        """Predecessors, best first (see the module docstring)."""
        on_ring = lanelet.id in self.ring

        def key(p) -> tuple:
            return ((p.id in self.ring) != on_ring, circulating and p.id in self.entry,
                    round(self.junction_turn(p, lanelet), 6), p.id)

        return sorted(self.previous(lanelet), key=key)

    def ranked_following(self, lanelet, prefer: frozenset[int] = frozenset()) -> list:
        """Successors, best first; ids in ``prefer`` come first."""
        on_ring = lanelet.id in self.ring

        def key(n) -> tuple:
            return (n.id not in prefer, (n.id in self.ring) != on_ring, round(self.junction_turn(lanelet, n), 6), n.id)

        return sorted(self.following(lanelet), key=key)

    def backward_chain(self, lanelet, length: float, circulating: bool, exclude: Iterable[int] = ()) -> list:
        """Predecessors of ``lanelet`` (driving order, without it) covering ``length`` m where the map allows."""
        chain: list = []
        used = set(exclude) | {lanelet.id}
        covered, cur = 0.0, lanelet
        while covered < length:
            options = [p for p in self.ranked_previous(cur, circulating) if p.id not in used]
            if circulating and cur.id in self.ring:
                # a circulating path keeps to the ring: on a small ring (DR_USA_Roundabout_EP, ~70 m round)
                # the chain would otherwise run round it and back out along an entry lane
                options = [p for p in options if p.id in self.ring]
            if not options:
                break
            cur = options[0]
            chain.insert(0, cur)
            used.add(cur.id)
            covered += self.length(cur)
        return chain

    def forward_chain(self, lanelet, length: float, prefer: frozenset[int] = frozenset(),
                      exclude: Iterable[int] = ()) -> list:
        """Successors of ``lanelet`` (without it) covering ``length`` m where the map allows (greedy)."""
        chain: list = []
        used = set(exclude) | {lanelet.id}
        covered, cur = 0.0, lanelet
        while covered < length:
            options = [n for n in self.ranked_following(cur, prefer) if n.id not in used]
            if not options:
                break
            cur = options[0]
            chain.append(cur)
            used.add(cur.id)
            covered += self.length(cur)
        return chain

    def forward_tree(self, lanelet, length: float, exclude: Iterable[int] = ()) -> list[list]:
        """Every successor chain of ``lanelet`` (without it) up to ``length`` m or a dead end."""
        out: list[list] = []
        base = set(exclude) | {lanelet.id}

        def grow(chain: list, covered: float) -> None:
            cur = chain[-1] if chain else lanelet
            used = base | {c.id for c in chain}
            options = [n for n in self.ranked_following(cur) if n.id not in used] if covered < length else []
            if not options:
                out.append(list(chain))
                return
            for n in options:
                grow(chain + [n], covered + self.length(n))

        grow([], 0.0)
        return out


def _ring_ids(following: dict[int, list]) -> frozenset[int]:
    """Lanelets on a cycle of the routing graph (strongly connected components of size > 1)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    ids = sorted(following)
    index = {i: k for k, i in enumerate(ids)}
    rows, cols = [], []
    for i, nxt in following.items():
        for n in nxt:
            rows.append(index[i])
            cols.append(index[n.id])
    if not ids:
        return frozenset()
    g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(ids), len(ids)))
    _, labels = connected_components(g, directed=True, connection="strong")
    sizes = np.bincount(labels)
    self_loop = {i for i, nxt in following.items() if any(n.id == i for n in nxt)}
    return frozenset(i for i in ids if sizes[labels[index[i]]] > 1 or i in self_loop)


def _entry_ids(yields: set[int], following: dict[int, list], previous: dict[int, list]) -> frozenset[int]:
    """Yield lanelets and the lanelets reachable only through them."""
    entry = set(yields)
    frontier = list(yields)
    while frontier:
        cur = frontier.pop()
        for n in following.get(cur, []):
            if n.id not in entry and all(p.id in entry for p in previous[n.id]):
                entry.add(n.id)
                frontier.append(n.id)
    return frozenset(entry)


# ---------------------------------------------------------------------------------------------------------------
def zones_from_right_of_way(
    lanelet_map,
    *,
    before_merging: float,
    before_circulating: float,
    after: float,
    search_ahead: float,
    merge_tolerance: float,
    merge_length: float,
    extend: bool = True,
    smoothing: float = 0.0,
    min_radius: float = 0.0,
) -> list[ConflictZone]:
    """Implementation of :func:`cpt_predictor.scene.conflicts.conflicts_from_map`."""
    from cpt_predictor.scene.junction_zones import junction_rules, junction_zones

    topo = LaneletTopology(lanelet_map)
    rules = sorted((r for r in lanelet_map.regulatoryElementLayer if isinstance(r, lanelet2.core.RightOfWay)),
                   key=lambda r: r.id)
    # rules away from a ring: every pair of routes through their lanelets (scene.junction_zones)
    at_junction = junction_zones(topo, junction_rules(topo, rules), before_merging=before_merging,
                                 before_circulating=before_circulating, after=after, search_ahead=search_ahead,
                                 merge_tolerance=merge_tolerance, merge_length=merge_length, smoothing=smoothing)
    zones: list[ConflictZone] = []
    for rule in rules:
        if rule.id in at_junction:
            zones.extend(at_junction[rule.id])
            continue
        yields = sorted(rule.yieldLanelets(), key=lambda ll: ll.id)
        rows = sorted(rule.rightOfWayLanelets(), key=lambda ll: ll.id)
        if not yields or not rows:
            _warn(f"RightOfWay {rule.id}: needs yield and right_of_way lanelets (has {len(yields)} and {len(rows)}); "
                  "skipped")
            continue
        stop = rule.stopLine
        stop_xy = None if stop is None else np.array([[p.x, p.y] for p in stop], dtype=float)
        pairs = [(y, r) for y in yields for r in rows]
        options = dict(before_merging=before_merging, before_circulating=before_circulating, after=after,
                       search_ahead=search_ahead, merge_tolerance=merge_tolerance, merge_length=merge_length,
                       extend=extend, smoothing=smoothing, min_radius=min_radius)
        for y in yields:
            of_y = []
            for r in rows:
                zid = f"rule_{rule.id}" if len(pairs) == 1 else f"rule_{rule.id}_{y.id}_{r.id}"
                zone = _pair_zone(topo, zid, rule.id, y, r, stop_xy, **options)
                if zone is not None:
                    of_y.append(zone)
            # a yield lanelet that fans out (DR_CHN_Roundabout_LN: a right-turn lane straight into the outer
            # ring lane) has branches its zones' merging paths do not follow: those get zones of their own
            extra = []
            for branch in _uncovered_branches(topo, y, of_y):
                for r in rows:
                    zid = f"rule_{rule.id}_{y.id}_{r.id}_{branch.id}"
                    zone = _pair_zone(topo, zid, rule.id, y, r, stop_xy, first=branch, quiet=True, **options)
                    same = [z for z in of_y + extra if z.merging.lanelet_ids == zone.merging.lanelet_ids
                            and z.circulating.lanelet_ids == zone.circulating.lanelet_ids] if zone else []
                    if zone is not None and not same:
                        extra.append(zone)
            zones.extend(of_y + extra)
    return zones


#: A branch after a yield lanelet is followed by a zone's merging path if it passes within this distance (m)
#: of the path's conflict point and of its point BRANCH_CHECK_BEFORE m before it (the merging assignment's
#: lateral tolerance, :data:`cpt_predictor.scene.assignment.DEFAULT_LATERAL_TOL`).
BRANCH_TOLERANCE = 1.75
BRANCH_CHECK_BEFORE = 10.0


def _uncovered_branches(topo: LaneletTopology, y, zones: list[ConflictZone]) -> list:
    """Successors of yield lanelet ``y`` whose chains no zone's merging path follows up to its conflict point."""
    if not zones:
        return []
    out = []
    for branch in topo.following(y):
        tails = topo.forward_tree(branch, DEFAULT_BRANCH_LOOKAHEAD, exclude=[y.id])
        covered = False
        for tail in tails:
            xy = _chain([y, branch] + tail)[0]
            for z in zones:
                pts = z.merging.point_at(np.array([-BRANCH_CHECK_BEFORE, 0.0]))
                if all(_distance_to_polyline(p, xy) <= BRANCH_TOLERANCE for p in pts):
                    covered = True
                    break
            if covered:
                break
        if not covered:
            out.append(branch)
    return out


#: How far (m) past a branch lanelet its chains are followed when checking coverage.
DEFAULT_BRANCH_LOOKAHEAD = 30.0


def _distance_to_polyline(p: NDArray, xy: NDArray) -> float:
    a, b = xy[:-1], xy[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def _pair_zone(topo: LaneletTopology, zid: str, rule_id: int, y, r, stop_xy, *, before_merging: float,
               before_circulating: float, after: float, search_ahead: float, merge_tolerance: float,
               merge_length: float, extend: bool, smoothing: float, min_radius: float, first=None,
               quiet: bool = False) -> ConflictZone | None:
    """The zone of yield lanelet ``y`` and right-of-way lanelet ``r`` (None if their paths never meet).

    With ``first`` only the merging chains that continue ``y`` with ``first`` are searched; ``quiet``
    skips the warning for paths that never meet.
    """
    a_back = topo.backward_chain(y, before_merging, circulating=False)
    b_back = topo.backward_chain(r, before_circulating, circulating=True)
    # circulating pieces: every lanelet of b_back + r + its successor tree, with its offset along its chain
    b_pieces: list[tuple[NDArray, float, list]] = []
    seen: set[tuple[int, ...]] = set()
    for tail in topo.forward_tree(r, search_ahead, exclude=[ll.id for ll in b_back]):
        chain = b_back + [r] + tail
        _, starts = _chain(chain)
        for k, ll in enumerate(chain):
            key = tuple(c.id for c in chain[:k + 1])
            if key not in seen:
                seen.add(key)
                b_pieces.append((topo._xy[ll.id], float(starts[k]), chain[:k + 1]))
    best = None
    for tail in topo.forward_tree(y, search_ahead, exclude=[ll.id for ll in a_back]):
        if first is not None and (not tail or tail[0].id != first.id):
            continue
        la = a_back + [y] + tail
        geo = first_conflict(_chain(la)[0], [(xy, s0) for xy, s0, _ in b_pieces], merge_tolerance, merge_length)
        if geo is not None and (best is None or (geo.s_merging, geo.s_circulating) < best[0][:2]):
            best = ((geo.s_merging, geo.s_circulating), geo, la)
    if best is None:
        if quiet:
            return None
        _warn(f"RightOfWay {rule_id}: the paths of yield lanelet {y.id} and right-of-way lanelet {r.id} never meet "
              f"within {search_ahead} m; zone {zid} skipped")
        return None
    _, geo, la = best
    lb = b_pieces[geo.piece][2]
    # build with a margin so that the smoothed paths (a little shorter) still cover before / after
    margin = SMOOTHING_MARGIN if smoothing > 0 else 0.0
    la, s_a = _trimmed(topo, la, geo.s_merging, before_merging + margin, after + margin, circulating=False,
                       prefer=frozenset())
    lb, s_b = _trimmed(topo, lb, geo.s_circulating, before_circulating + margin, after + margin, circulating=True,
                       prefer=frozenset(ll.id for ll in la), margin=margin)
    ids_a = _lanelets_within(la, s_a - before_merging, s_a + after)
    ids_b = _lanelets_within(lb, s_b - before_circulating, s_b + after)
    s_b_chain = s_b
    xy_a, xy_b = _chain(la)[0], _chain(lb)[0]
    if extend:
        xy_a, s_a = extended_straight(xy_a, s_a, before_merging + margin, after + margin)
        xy_b, s_b = extended_straight(xy_b, s_b, before_circulating + margin, after + margin)
    if smoothing > 0:
        xy_a, s_a = smoothed_for_projection(xy_a, s_a, geo.point, smoothing, min_radius, (before_merging, after))
        xy_b, s_b = smoothed_for_projection(xy_b, s_b, geo.point, smoothing, min_radius, (before_circulating, after))
    # exactly the requested coverage (where the map, or the extension, has it)
    xy_a, s_a = cut_polyline(xy_a, s_a - before_merging, s_a + after), min(s_a, before_merging)
    xy_b, s_b = cut_polyline(xy_b, s_b - before_circulating, s_b + after), min(s_b, before_circulating)
    # on a small ring the circulating path would run round into its own part past the conflict point
    cut = self_overlap_cut(xy_b, s_b)
    if cut > 0:
        xy_b, s_b = cut_polyline(xy_b, cut, np.inf), s_b - cut
        ids_b = _lanelets_within(lb, s_b_chain - s_b, s_b_chain + after)
    merging = ReferencePath(xy_a, s_origin=s_a, name=path_key(zid, "merging"), lanelet_ids=ids_a)
    circulating = ReferencePath(xy_b, s_origin=s_b, name=path_key(zid, "circulating"), lanelet_ids=ids_b)
    stop_line_s = None
    if stop_xy is not None and len(stop_xy) >= 1:
        s_stop = stop_line_position(merging, stop_xy)
        if s_stop > 0:
            _warn(f"RightOfWay {rule_id}: stop line lies {s_stop:.2f} m past the conflict point on the merging path of "
                  f"zone {zid}; stop_line_s left unset")
        else:
            stop_line_s = s_stop
    return ConflictZone(id=zid, merging=merging, circulating=circulating, point=geo.point,
                        stop_line_s=stop_line_s, rule_id=int(rule_id))


def self_overlap_cut(xy: NDArray, s_cp: float, clearance: float = SELF_OVERLAP_CLEARANCE) -> float:
    """Arc length to cut from the start of a path so that its part before ``s_cp`` keeps off its part past it.

    A vertex before the conflict point that lies within ``clearance`` of a vertex past it, although the
    two are more than ``3 * clearance`` apart along the path, means the path has come round (a ring
    shorter than the path); everything up to the vertex after the last such vertex is cut (0 if none).
    """
    xy = np.asarray(xy, dtype=float)
    arclen = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    before = np.flatnonzero(arclen < s_cp)
    after = np.flatnonzero(arclen > s_cp)
    if not before.size or not after.size:
        return 0.0
    d = np.linalg.norm(xy[before][:, None, :] - xy[after][None, :, :], axis=2)
    sep = arclen[after][None, :] - arclen[before][:, None]
    close = np.any((d < clearance) & (sep > 3 * clearance), axis=1)
    if not close.any():
        return 0.0
    return float(arclen[before[np.flatnonzero(close)[-1]] + 1])


def _trimmed(topo: LaneletTopology, chain: list, s_cp: float, before: float, after: float, *, circulating: bool,
             prefer: frozenset[int], margin: float = 0.0) -> tuple[list, float]:
    """The fewest whole lanelets around the conflict point covering ``before`` / ``after`` where the map allows.

    Cuts the chain after the lanelet holding the conflict point (arc length ``s_cp``), drops leading
    lanelets not needed for ``before`` (or adds predecessors), then adds successors for ``after``.
    Returns the chain and the conflict point's arc length along it.  A circulating chain on a ring whose
    successors not yet in the chain leave the ring or cover less than ``after - margin`` follows the ring
    again through its own lanelets (a small ring).
    """
    _, starts = _chain(chain)
    ends = starts[1:]
    k = min(int(np.searchsorted(ends, s_cp - 1e-6)), len(chain) - 1)
    chain = list(chain[:k + 1])
    if s_cp < before:
        extra = topo.backward_chain(chain[0], before - s_cp, circulating=circulating, exclude=[c.id for c in chain])
        if extra:
            _, starts = _chain(extra + chain)
            s_cp += float(starts[len(extra)])
            chain = extra + chain
    else:
        while len(chain) > 1 and s_cp - topo.length(chain[0]) >= before:
            s_cp -= float(_chain(chain[:2])[1][1])
            chain = chain[1:]
    _, starts = _chain(chain)
    covered_after = float(starts[-1] - s_cp)
    if covered_after < after:
        ahead = topo.forward_chain(chain[-1], after - covered_after, prefer=prefer, exclude=[c.id for c in chain])
        on_ring = chain[-1].id in topo.ring
        if circulating and on_ring and (not ahead or ahead[0].id not in topo.ring
                                        or sum(topo.length(c) for c in ahead) < after - margin - covered_after):
            # a ring shorter than the path: the part past the conflict point follows the ring again (the part
            # before it is cut where the two come close, :func:`self_overlap_cut`), not an exit or a straight line
            again = topo.forward_chain(chain[-1], after - covered_after, prefer=prefer)
            if again and again[0].id in topo.ring:
                ahead = again
        chain += ahead
    return chain, s_cp



def _lanelets_within(chain: list, s_from: float, s_to: float) -> tuple[int, ...]:
    """Ids of the chain's lanelets that overlap arc lengths [s_from, s_to]."""
    _, starts = _chain(chain)
    return tuple(ll.id for k, ll in enumerate(chain) if starts[k + 1] > s_from + 1e-6 and starts[k] < s_to - 1e-6)
