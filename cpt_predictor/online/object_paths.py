"""The predicted path of an object in no pair: along its path at constant speed (no ROS import).

``PredictedObjects`` must hold every tracked object (a planner plans around what it contains), but
the model predicts only the targets at a conflict point. Every other object gets one path, with
confidence 1, over the same horizon and step as the modes:

* an object on one of the map's reference paths (the zones' merging and circulating paths: lanelet
  chains through the routing graph) within :data:`ON_PATH_M` of it and heading within
  :data:`ON_PATH_HEADING_RAD` of its direction moves along that path at its current speed
  (the nearest such path, the first of the nearest on a tie; the heading of each pose is the direction
  of its step along the path);
* any other object (off the paths, or moving against them) moves in a straight line along its
  heading at its current speed, as Autoware's ``map_based_prediction`` does for objects off the lanes.

An object whose speed is not finite stands still.

All objects and paths of a frame are computed at once (:class:`PathTable`: the paths' vertices and segments
end to end): per path only the nearest-vertex query and one ``searchsorted``; the projections
(:meth:`ReferencePath.project <cpt_predictor.scene.reference_path.ReferencePath.project>`) and the points
(:meth:`~cpt_predictor.scene.reference_path.ReferencePath.point_at`) are the same operations on the same numbers
as each path's own, so the result is the same to the bit (``test/test_object_paths.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.scene.reference_path import ReferencePath, feet_on_adjacent_segments

#: Lateral distance (m) within which an object is taken to drive on a path.
ON_PATH_M = 2.0
#: Heading difference (rad) within which an object drives along a path (not across or against it).
ON_PATH_HEADING_RAD = np.pi / 4
#: Distance (m) to a path's nearest vertex beyond which an object is not projected onto it.
NEAR_PATH_M = 4 * ON_PATH_M + 10.0


class PathTable:
    """A sequence of reference paths end to end: vertices, arc lengths and segments concatenated, with each
    path's offsets into them (one gather serves every path)."""

    def __init__(self, paths: Sequence[ReferencePath]) -> None:
        """The table of ``paths`` (kept: their order is the tie rule's)."""
        self.paths = tuple(paths)
        segs = [p.segment_arrays() for p in self.paths]
        n_vert = np.array([len(p.xy) for p in self.paths], dtype=np.intp)
        self.vert_off = np.concatenate([[0], np.cumsum(n_vert)[:-1]]).astype(np.intp)
        self.seg_off = np.concatenate([[0], np.cumsum(n_vert - 1)[:-1]]).astype(np.intp)
        self.n_seg = n_vert - 1
        self.s_origin = np.array([p.s_origin for p in self.paths], dtype=float)
        self.xy = np.concatenate([p.xy for p in self.paths])
        self.arclength = np.concatenate([p.arclength for p in self.paths])
        self.seg_dir = np.concatenate([s[0] for s in segs])
        self.seg_len = np.concatenate([s[1] for s in segs])
        self.seg_heading = np.concatenate([s[2] for s in segs])


_TABLES: dict[tuple[int, ...], PathTable] = {}


def path_table(paths: Sequence[ReferencePath]) -> PathTable:
    """The :class:`PathTable` of ``paths``, made once per sequence of path objects (the node's map paths)."""
    key = tuple(id(p) for p in paths)
    table = _TABLES.get(key)
    if table is None:
        if len(_TABLES) >= 8:
            _TABLES.clear()
        table = _TABLES[key] = PathTable(paths)  # (it holds the paths: their ids stay theirs)
    return table


def _nearest_ok_path(table: PathTable, pos: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(best path index (n,), -1: none; its arc length (n,)) per object: the :meth:`ReferencePath.project` of
    every object near every path at once, then the nearest path it drives along (the first on a tie)."""
    n = len(pos)
    rows, objs, verts = [], [], []
    for i, path in enumerate(table.paths):
        idx, vert = path.nearest_vertices(pos, NEAR_PATH_M)
        if len(idx):
            rows.append(np.full(len(idx), i, dtype=np.intp))
            objs.append(idx)
            verts.append(np.asarray(vert, dtype=np.intp))
    best, best_s = np.full(n, -1), np.zeros(n)
    if not rows:
        return best, best_s
    P, O, V = np.concatenate(rows), np.concatenate(objs), np.concatenate(verts)
    # ReferencePath._project_near, for every (path, object) candidate at once
    n_seg = table.n_seg[P]
    seg = np.stack([np.maximum(V - 1, 0), np.minimum(V, n_seg - 1)])
    g_seg, g_vert = seg + table.seg_off[P], seg + table.vert_off[P]
    pick, t, d = feet_on_adjacent_segments(pos[O], table.xy[g_vert], table.seg_dir[g_seg], table.seg_len[g_seg],
                                           seg == 0, seg == n_seg - 1)
    chosen = seg[pick]
    s = table.arclength[chosen + table.vert_off[P]] + t - table.s_origin[P]
    path_heading = table.seg_heading[chosen + table.seg_off[P]]
    with np.errstate(invalid="ignore"):
        turn = (yaw[O] - path_heading + np.pi) % (2 * np.pi) - np.pi
        ok = (np.abs(d) <= ON_PATH_M) & (np.abs(turn) <= ON_PATH_HEADING_RAD)
    P, O, s, dist = P[ok], O[ok], s[ok], np.abs(d[ok])
    order = np.lexsort((P, dist, O))  # per object: the smallest |d|, then the first path
    first = order[np.concatenate([[True], O[order][1:] != O[order][:-1]])] if len(order) else order
    best[O[first]], best_s[O[first]] = P[first], s[first]
    return best, best_s


def _points_along(table: PathTable, path_of: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(m, k, 2): :meth:`ReferencePath.point_at` of arc lengths ``s`` (m, k) on path ``path_of`` (m,) of the table."""
    a = s + table.s_origin[path_of][:, None]
    seg = np.empty(a.shape, dtype=np.intp)
    for i in np.unique(path_of):
        on = path_of == i
        seg[on] = np.clip(np.searchsorted(table.paths[i].arclength, a[on], side="right") - 1, 0, table.n_seg[i] - 1)
    g_vert, g_seg = seg + table.vert_off[path_of][:, None], seg + table.seg_off[path_of][:, None]
    t = a - table.arclength[g_vert]
    u = table.seg_dir[g_seg]
    normal = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    return table.xy[g_vert] + t[..., None] * u + 0.0 * normal  # (as ReferencePath.cartesian with d = 0)


def constant_speed_paths(states: Sequence[ObjectState], paths: Sequence[ReferencePath],
                         times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xy (n, k, 2), heading (n, k)) of each state at ``times`` (s after its stamp): module docstring."""
    n, k = len(states), len(times)
    xy = np.empty((n, k, 2))
    heading = np.empty((n, k))
    if n == 0:
        return xy, heading
    pos = np.array([[s.x, s.y] for s in states], dtype=float)
    yaw = np.array([s.heading for s in states], dtype=float)
    speed = np.array([s.speed if np.isfinite(s.speed) else 0.0 for s in states], dtype=float)
    dist = speed[:, None] * np.asarray(times, dtype=float)[None, :]
    if paths:
        table = path_table(paths)
        best, best_s = _nearest_ok_path(table, pos, yaw)
    else:
        best, best_s = np.full(n, -1), np.zeros(n)
    straight = best < 0
    xy[straight] = pos[straight, None, :] + dist[straight, :, None] * np.stack(
        [np.cos(yaw[straight]), np.sin(yaw[straight])], axis=-1)[:, None, :]
    heading[straight] = yaw[straight, None]
    on = np.flatnonzero(~straight)
    if len(on):
        pts = _points_along(table, best[on], np.concatenate([best_s[on, None], best_s[on, None] + dist[on]], axis=1))
        xy[on] = pts[:, 1:]  # (now, then each step)
        step = np.diff(pts, axis=1)  # the heading of each step: the path's direction there
        moving = np.hypot(step[..., 0], step[..., 1]) > 1e-6
        heading[on] = np.where(moving, np.arctan2(step[..., 1], step[..., 0]), yaw[on, None])
    return xy, heading
