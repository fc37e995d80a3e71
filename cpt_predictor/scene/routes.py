"""Where the interacting vehicle can leave its path before the conflict point: the map's exits, and I's motion.

The circulating path of a zone runs along the ring (or the priority road) through the conflict point (CP).
A vehicle on it may leave before the CP: a roundabout exit, a turn off the priority road.  Such a vehicle
never contests the CP, so for the target it counts like one that yields (the pair model folds the
probability in: :mod:`cpt_predictor.model.route`).  This module holds the map-derived part, pure (no ROS):

* :func:`path_exits`: the branches of a path's lanelets onto lanelets off the path that do not lead back onto
  it within :data:`REJOIN_M` (so a ring's parallel lanelet is not an exit), each with its branch point ``s``
  on the path (signed like the path, negative before the CP) and the branch's centerline in the path's
  Frenet frame (``s``, ``d``), from which the side of the exit and its lateral offset at any ``s`` follow;
* :func:`scene_exits`: the exits of every zone's circulating path up to :data:`EXIT_AHEAD_M` past the CP
  (a vehicle turning off right after the CP may cut the corner and leave the path before it);
* :func:`route_features`: what a driver sees of I relative to the exits ahead, from I's trailing window on
  the path (``s``, ``d`` and speed): the distance to each exit's branch point (nearest first), I's lateral
  position toward the nearest exit's side (m), its lateral heading toward it (rad, from the window's last
  0.3 s), and where it sits between the path and the exit's centerline (1 on the path, 0 on the exit;
  defined once the exit has diverged by :data:`DIVERGED_M`).

An exit stays a candidate until I is :data:`EXIT_BEHIND_M` past its branch point: a leaving vehicle
diverges gradually, and the path assignment keeps it on the path for a few metres more.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.model.route import MAX_EXITS
from cpt_predictor.scene.reference_path import ReferencePath

__all__ = ["MAX_EXITS", "ExitSet", "ExitTables", "PathExit", "RouteFeatures", "exit_from_polyline", "exit_set",
           "exit_tables", "path_exits", "route_features", "route_features_of_rows", "scene_exits"]

FloatArray = NDArray[np.float64]

#: Branches up to this far (m) past the conflict point are exits "before" it (see the module docstring).
EXIT_AHEAD_M = 5.0
#: An exit is a candidate until the vehicle is this far (m) past its branch point.
EXIT_BEHIND_M = 8.0
#: A branch whose lanelets lead back onto the path within this many metres is not an exit (a parallel lane).
REJOIN_M = 30.0
#: The exit's centerline must be this far (m) off the path before "between the path and the exit" is defined.
DIVERGED_M = 0.5
#: Lateral heading from the window's last this many samples.
HEADING_SAMPLES = 3


@dataclass(frozen=True, eq=False)
class PathExit:
    """One exit of a path: its branch point and the branch's centerline in the path's Frenet frame."""

    s: float  # branch point (m, signed on the path: negative before the conflict point)
    lanelet_id: int  # the first lanelet off the path (-1: given as a polyline)
    s_profile: FloatArray = field(repr=False)  # the branch centerline's s (increasing) ...
    d_profile: FloatArray = field(repr=False)  # ... and d (m, left of the path positive)

    @property
    def side(self) -> float:
        """+1 if the exit leaves to the left of the path, -1 to the right."""
        return 1.0 if float(self.d_profile[-1]) >= 0.0 else -1.0

    def lateral_at(self, s: ArrayLike) -> FloatArray:
        """The branch centerline's d at ``s`` (0 before its branch point, its last value beyond it)."""
        return np.interp(np.asarray(s, dtype=float), self.s_profile, self.d_profile, left=0.0)


def exit_from_polyline(path: ReferencePath, xy: ArrayLike, lanelet_id: int = -1) -> PathExit:
    """The exit whose centerline (driving order, starting at the branch point) is the polyline ``xy``."""
    s, d = path.frenet(np.asarray(xy, dtype=float).reshape(-1, 2))
    keep = np.isfinite(s) & np.isfinite(d)
    s, d = s[keep], d[keep]
    if s.size == 0:
        raise ValueError(f"exit {lanelet_id}: its centerline does not project onto path {path.name}")
    # the profile as a function of s: keep it increasing (the projection of a branch bending away may stall)
    inc = np.concatenate([[True], np.diff(np.maximum.accumulate(s)) > 1e-6])
    return PathExit(float(s[0]), int(lanelet_id), s[inc], d[inc])


def path_exits(path: ReferencePath, topology, rejoin_m: float = REJOIN_M) -> tuple[PathExit, ...]:
    """The exits of a path built from lanelets (``path.lanelet_ids``), sorted by branch point.

    ``topology``: a :class:`cpt_predictor.scene.lanelet_paths.LaneletTopology` of the path's map.  A path
    without lanelet ids has no exits.
    """
    from cpt_predictor.scene.lanelet_paths import centerline_xy

    ids = set(path.lanelet_ids)
    if not ids:
        return ()
    layer = topology.lanelet_map.laneletLayer
    found: dict[int, PathExit] = {}
    for lid in path.lanelet_ids:
        for nxt in topology.following(layer[lid]):
            if nxt.id in ids or nxt.id in found:
                continue
            chains = topology.forward_tree(nxt, rejoin_m)
            if any(ll.id in ids for chain in chains for ll in chain):
                continue  # it leads back onto the path: a parallel lane, not an exit
            try:
                found[nxt.id] = exit_from_polyline(path, centerline_xy(nxt), nxt.id)
            except ValueError:
                continue
    return tuple(sorted(found.values(), key=lambda e: (e.s, e.lanelet_id)))


def scene_exits(zones, lanelet_map, ahead_m: float = EXIT_AHEAD_M) -> dict[str, tuple[PathExit, ...]]:
    """Zone id -> the exits of its circulating path before ``ahead_m`` past the CP (empty without a map).

    ``zones``: :class:`cpt_predictor.scene.conflicts.ConflictZone` s built from ``lanelet_map``.
    """
    if lanelet_map is None:
        return {str(z.id): () for z in zones}
    from cpt_predictor.scene.lanelet_paths import LaneletTopology

    topology = LaneletTopology(lanelet_map)
    return {str(z.id): tuple(e for e in path_exits(z.circulating, topology) if e.s < ahead_m) for z in zones}


@dataclass(frozen=True)
class RouteFeatures:
    """I's situation against the exits ahead, for B pair-frames (see :func:`route_features`).

    ``gap`` (B, K): metres from I to each candidate exit's branch point, nearest first (inf: no such exit;
    negative: I is past the branch point); ``outward``: I's lateral offset toward the nearest exit's side
    (m); ``heading``: I's lateral heading toward it (rad); ``between``: where I sits between the exit's
    centerline (0) and the path (1), NaN before the exit has diverged; ``speed``: I's speed (m/s).
    """

    gap: FloatArray
    outward: FloatArray
    heading: FloatArray
    between: FloatArray
    speed: FloatArray

    @property
    def has_exit(self) -> np.ndarray:
        """(B,) some exit is still ahead of I before the CP."""
        return np.isfinite(self.gap[:, 0])


@dataclass(frozen=True, eq=False)
class ExitSet:
    """The exits of one path as arrays, for :func:`route_features` (built once per path: :func:`exit_set`).

    ``branch`` (K,) and ``side`` (K,); ``lateral`` (K, M): each exit's centerline offset d on a grid of s
    from ``s0`` every ``ds`` metres (0 before its branch point, its last value beyond its end).
    """

    branch: FloatArray
    side: FloatArray
    s0: float
    ds: float
    lateral: FloatArray

    def __len__(self) -> int:
        return int(self.branch.shape[0])


#: Grid step (m) of :attr:`ExitSet.lateral`.
LATERAL_GRID_M = 0.25


@functools.lru_cache(maxsize=256)
def exit_set(exits: tuple[PathExit, ...]) -> ExitSet:
    """The :class:`ExitSet` of a tuple of exits (cached: a zone's exits are built once)."""
    if not exits:
        return ExitSet(np.empty(0), np.empty(0), 0.0, LATERAL_GRID_M, np.zeros((0, 1)))
    lo = min(float(e.s_profile[0]) for e in exits) - LATERAL_GRID_M
    hi = max(float(e.s_profile[-1]) for e in exits) + LATERAL_GRID_M
    grid = np.arange(lo, hi + LATERAL_GRID_M, LATERAL_GRID_M)
    return ExitSet(np.array([e.s for e in exits]), np.array([e.side for e in exits]), lo, LATERAL_GRID_M,
                   np.stack([e.lateral_at(grid) for e in exits]))


@dataclass(frozen=True, eq=False)
class ExitTables:
    """Several paths' :class:`ExitSet` s side by side (row z: table z), for :func:`route_features_of_rows`.

    ``branch`` (Z, K) and ``side`` (Z, K) padded with inf and 0 to the most exits K of any table; ``count``
    (Z,) each table's exits; ``s0``, ``ds``, ``cells`` (Z,): each table's lateral grid (start, step, cells per
    exit); ``lateral``: every table's (exits, cells) grid flattened one after the other, table z from
    ``offset[z]`` (a table without exits points at one 0 cell).
    """

    branch: FloatArray
    side: FloatArray
    count: np.ndarray
    s0: FloatArray
    ds: FloatArray
    cells: np.ndarray
    offset: np.ndarray
    lateral: FloatArray


def exit_tables(tables: Sequence[ExitSet]) -> ExitTables:
    """The :class:`ExitTables` of ``tables`` (a scene's zones, built once)."""
    Z = len(tables)
    K = max([len(t) for t in tables], default=0)
    branch, side = np.full((Z, K), np.inf), np.zeros((Z, K))
    parts, offset, a = [], [], 0
    for z, t in enumerate(tables):
        branch[z, :len(t)], side[z, :len(t)] = t.branch, t.side
        flat = t.lateral.ravel() if len(t) else np.zeros(1)
        parts.append(flat)
        offset.append(a)
        a += flat.size
    cells = [t.lateral.shape[1] if len(t) else 1 for t in tables]
    return ExitTables(branch, side, np.array([len(t) for t in tables], dtype=np.int64),
                      np.array([t.s0 for t in tables], dtype=float), np.array([t.ds for t in tables], dtype=float),
                      np.array(cells, dtype=np.int64), np.array(offset, dtype=np.int64),
                      np.concatenate(parts) if parts else np.zeros(0))


def route_features(exits: Sequence[PathExit] | ExitSet, s_I: ArrayLike, d_I: ArrayLike, v_I: ArrayLike,
                   behind_m: float = EXIT_BEHIND_M, max_exits: int = MAX_EXITS) -> RouteFeatures:
    """:class:`RouteFeatures` of B interacting vehicles on one path with ``exits``, from their windows.

    ``s_I``, ``d_I``, ``v_I``: (B, W) I's arc length, lateral offset and speed on the path, oldest first
    (W >= 1; the heading needs W > :data:`HEADING_SAMPLES`, else 0).  NaN offsets give 0 outward / heading.
    ``exits``: a tuple of :class:`PathExit` or its :class:`ExitSet` (the node builds it once per zone).
    """
    table = exits if isinstance(exits, ExitSet) else exit_set(tuple(exits))
    s = np.atleast_2d(np.asarray(s_I, dtype=float))
    return route_features_of_rows(_one_table(table), np.zeros(s.shape[0], dtype=np.int64), s, d_I, v_I,
                                  behind_m, max_exits)


@functools.lru_cache(maxsize=256)
def _one_table(table: ExitSet) -> ExitTables:
    return exit_tables([table])


def route_features_of_rows(tables: ExitTables, table_of_row: ArrayLike, s_I: ArrayLike, d_I: ArrayLike,
                           v_I: ArrayLike, behind_m: float = EXIT_BEHIND_M, max_exits: int = MAX_EXITS
                           ) -> RouteFeatures:
    """:func:`route_features` of B vehicles, row b on the path of table ``table_of_row[b]`` of ``tables``.

    Row by row the same operations as one table's :func:`route_features` (the same bits whatever the
    rows' tables and grouping: every step is elementwise).
    """
    which = np.asarray(table_of_row, dtype=np.int64)
    s = np.atleast_2d(np.asarray(s_I, dtype=float))
    B = s.shape[0]
    speed = np.atleast_2d(np.asarray(v_I, dtype=float))[:, -1].copy()
    none = tables.count[which] == 0  # rows whose path has no exits
    if B == 0 or none.all():
        return RouteFeatures(gap=np.full((B, max_exits), np.inf), outward=np.zeros(B), heading=np.zeros(B),
                             between=np.full(B, np.nan), speed=speed)
    d = np.atleast_2d(np.asarray(d_I, dtype=float))
    s_now = s[:, -1]
    d_last = d[:, -1]
    nan_d = np.isnan(d_last)
    d_now = np.where(nan_d, 0.0, d_last)  # NaN (no lateral offset known): on the path
    g = tables.branch[which] - s_now[:, None]  # padding: inf, after every exit of the row's own table
    g[~(g > -behind_m)] = np.inf  # NaN too, as np.where(g > -behind_m, g, inf)
    near = np.argmin(g, axis=1)  # the first of the smallest, as a stable sort's first
    K = g.shape[1]
    if K > 1:
        g.sort(axis=1, kind="stable")
    if K >= max_exits:
        gap = g[:, :max_exits] if K > max_exits else g
    else:
        gap = np.full((B, max_exits), np.inf)
        gap[:, :K] = g
    has = gap[:, 0] < np.inf
    lag = HEADING_SAMPLES if s.shape[1] > HEADING_SAMPLES else 0
    if lag:
        dd = d_last - d[:, -1 - lag]
        dd[np.isnan(dd)] = 0.0
        lateral_heading = np.arctan2(dd, np.maximum(s_now - s[:, -1 - lag], 0.05))
    else:
        lateral_heading = np.zeros(B)
    side = tables.side[which, near]
    side[~has] = 0.0
    cells = tables.cells[which]
    cell = ((s_now - tables.s0[which]) / tables.ds[which] + 0.5).astype(np.int64)
    np.clip(cell, 0, cells - 1, out=cell)
    d_exit = tables.lateral[tables.offset[which] + near * cells + cell]
    d_exit[~has] = 0.0
    diverged = has & (np.abs(d_exit) > DIVERGED_M)
    between = np.full(B, np.nan)
    if diverged.any():
        between[diverged] = (d_now[diverged] - d_exit[diverged]) / (-d_exit[diverged])
    outward, heading = side * d_now, side * lateral_heading
    if none.any():  # a path without exits: no cue (0, not the -0.0 of a negative offset times side 0)
        outward[none] = 0.0
        heading[none] = 0.0
    return RouteFeatures(gap=gap, outward=outward, heading=heading, between=between, speed=speed)
