"""Conflict zones from a Lanelet2 map: one per (yield lanelet, right-of-way lanelet) pair of each RightOfWay rule.

:func:`conflicts_from_map` follows the chains of :mod:`cpt_predictor.scene.lanelet_paths` from the two
lanelets, finds where they first meet (:func:`~cpt_predictor.scene.conflict_geometry.first_conflict`),
and cuts, extends and smooths both paths to the zone's coverage around that point.
"""

from __future__ import annotations

import warnings

import lanelet2
import numpy as np
from numpy.typing import NDArray

from cpt_predictor.scene.conflict_geometry import (
    DEFAULT_MERGE_LENGTH,
    DEFAULT_MERGE_TOLERANCE,
    first_conflict,
    stop_line_position,
)
from cpt_predictor.scene.conflicts import (
    DEFAULT_AFTER,
    DEFAULT_BEFORE_CIRCULATING,
    DEFAULT_BEFORE_MERGING,
    DEFAULT_MIN_RADIUS,
    DEFAULT_SMOOTHING,
    ConflictZone,
    SceneWarning,
    path_key,
)
from cpt_predictor.scene.junction_zones import junction_rules, junction_zones
from cpt_predictor.scene.lanelet_paths import LaneletTopology, chain_and_starts
from cpt_predictor.scene.polylines import cut_polyline, extended_straight, smoothed_for_projection
from cpt_predictor.scene.reference_path import ReferencePath

#: Extra length (m) of the chains built before smoothing, so that the smoothed paths keep their coverage.
SMOOTHING_MARGIN = 15.0
#: The part of a circulating path before its conflict point keeps this far (m) from its part past it
#: (:func:`self_overlap_cut`; vehicles on a small ring would otherwise project onto both).
SELF_OVERLAP_CLEARANCE = 8.0
#: How far (m) past the yield / right-of-way lanelet the successors are searched for the conflict point.
DEFAULT_SEARCH_AHEAD = 30.0


def _warn(message: str) -> None:
    """A :class:`SceneWarning` attributed to the caller of the function that calls this."""
    warnings.warn(message, SceneWarning, stacklevel=3)


def conflicts_from_map(
    lanelet_map,  # lanelet2.core.LaneletMap
    *,
    before_merging: float = DEFAULT_BEFORE_MERGING,
    before_circulating: float = DEFAULT_BEFORE_CIRCULATING,
    after: float = DEFAULT_AFTER,
    search_ahead: float = DEFAULT_SEARCH_AHEAD,
    merge_tolerance: float = DEFAULT_MERGE_TOLERANCE,
    merge_length: float = DEFAULT_MERGE_LENGTH,
    extend: bool = True,
    smoothing: float = DEFAULT_SMOOTHING,
    min_radius: float = DEFAULT_MIN_RADIUS,
) -> list[ConflictZone]:
    """One zone per (yield lanelet, right-of-way lanelet) pair of each RightOfWay regulatory element.

    The merging path is the yield lanelet with predecessors (at least ``before_merging`` m before the
    conflict point where the map has them) and successors (``after`` m past it); the circulating path
    is the right-of-way lanelet extended likewise (``before_circulating``).  Successor branches up to
    ``search_ahead`` m are searched for the earliest conflict point along the merging path; where
    several predecessors or successors exist, the chains follow the roundabout ring for the circulating
    path and the approach road for the merging path (see :mod:`cpt_predictor.scene.lanelet_paths`).
    Where the map ends sooner (e.g. an entry lanelet at the map's edge) and ``extend`` is true, the
    path is extended straight along its first / last segment to the required coverage (the same
    straight line :meth:`ReferencePath.frenet` extrapolates along); ``lanelet_ids`` lists the lanelets
    only.  The paths are then smoothed with a Gaussian of ``smoothing`` m, more where needed to reach a
    radius of curvature of ``min_radius`` (Lanelet2 centerlines kink where lanelets join; see
    :func:`~cpt_predictor.scene.polylines.smoothed_for_projection`) and cut to
    exactly ``before`` / ``after`` m around the conflict point; ``point`` is the conflict point of the
    unsmoothed centerlines and ``s = 0`` on each path is its projection.  The zone id is
    ``rule_<id>``, or ``rule_<id>_<yield>_<row>`` when a rule has several pairs.  Pairs whose paths
    never meet within ``search_ahead`` are skipped with a :class:`SceneWarning`.  A yield lanelet
    whose successors fan out into branches that none of its zones' merging paths follows to the
    conflict point (a right-turn lane straight into the outer ring lane) gets, per such branch and
    right-of-way lanelet whose paths meet, a zone ``rule_<id>_<yield>_<row>_<branch>`` of its own.
    On a ring too small for ``before_circulating + after`` the circulating path follows the ring past
    the conflict point and starts where its part before the conflict point would come within
    :data:`SELF_OVERLAP_CLEARANCE` of that part.
    """
    topo = LaneletTopology(lanelet_map)
    rules = sorted((r for r in lanelet_map.regulatoryElementLayer if isinstance(r, lanelet2.core.RightOfWay)),
                   key=lambda r: r.id)
    # rules away from a ring: every pair of routes through their lanelets that meets (scene.junction_zones)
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
            xy = chain_and_starts([y, branch] + tail)[0]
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
        _, starts = chain_and_starts(chain)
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
        geo = first_conflict(chain_and_starts(la)[0], [(xy, s0) for xy, s0, _ in b_pieces], merge_tolerance,
                             merge_length)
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
    xy_a, xy_b = chain_and_starts(la)[0], chain_and_starts(lb)[0]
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
    _, starts = chain_and_starts(chain)
    ends = starts[1:]
    k = min(int(np.searchsorted(ends, s_cp - 1e-6)), len(chain) - 1)
    chain = list(chain[:k + 1])
    if s_cp < before:
        extra = topo.backward_chain(chain[0], before - s_cp, circulating=circulating, exclude=[c.id for c in chain])
        if extra:
            _, starts = chain_and_starts(extra + chain)
            s_cp += float(starts[len(extra)])
            chain = extra + chain
    else:
        while len(chain) > 1 and s_cp - topo.length(chain[0]) >= before:
            s_cp -= float(chain_and_starts(chain[:2])[1][1])
            chain = chain[1:]
    _, starts = chain_and_starts(chain)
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
    _, starts = chain_and_starts(chain)
    return tuple(ll.id for k, ll in enumerate(chain) if starts[k + 1] > s_from + 1e-6 and starts[k] < s_to - 1e-6)
