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

The zones built from these chains are :mod:`cpt_predictor.scene.map_zones`'s.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import lanelet2
import numpy as np
from lanelet2.routing import RoutingGraph
from lanelet2.traffic_rules import Locations, Participants
from numpy.typing import NDArray

from cpt_predictor.scene.reference_path import wrap_angle

#: Consecutive lanelets whose centerlines are farther apart than this (m) do not form a chain.
CHAIN_GAP_TOLERANCE = 0.5


class LaneletPathError(ValueError):
    """A lanelet sequence does not form a path (unknown id, gap between centerlines, ...)."""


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
    return chain_and_starts(lanelets, gap_tolerance)[0]


def chain_and_starts(lanelets: Sequence, gap_tolerance: float = CHAIN_GAP_TOLERANCE) -> tuple[NDArray, NDArray]:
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
