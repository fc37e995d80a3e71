"""A reference path (a lane centerline) and the Frenet coordinates (s, d) of points relative to it.

The longitudinal coordinate ``s`` is signed relative to the path's *conflict point* (the paper's shared
zero in its Fig. 5): ``s < 0`` before it, ``s > 0`` past it.  ``d`` is the signed lateral offset, left of
the driving direction positive.  Points before the path's start and past its end are projected onto the
straight extensions of the first and last segments, so ``s`` keeps growing linearly there (Lanelet2's
``toArcCoordinates`` clamps them to the ends instead).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Default maximum spacing (m) between the vertices kept by :class:`ReferencePath`.  The path is densified
#: (points inserted on the straight segments, so its geometry is unchanged) which makes the nearest
#: vertex a reliable guide to the nearest segment.
DEFAULT_MAX_SPACING = 0.5

#: Consecutive input points closer than this (m) are treated as duplicates and dropped.
DUPLICATE_TOLERANCE = 1e-6


def feet_on_adjacent_segments(
    p: NDArray, start: NDArray, direction: NDArray, length: NDArray, first: NDArray, last: NDArray
) -> tuple[tuple[NDArray, NDArray], NDArray, NDArray]:
    """Project points ``p`` (M, 2) onto their two candidate segments and keep the closer: (pick, t, d).

    Row 0 and 1 of ``start`` (2, M, 2), ``direction`` (unit, 2, M, 2), ``length`` (2, M) describe the
    candidates; ``first`` / ``last`` (2, M) mark a path's first / last segment, extended to infinity
    (no clamping at the path's ends).  The second candidate wins only if strictly closer.  ``pick``
    indexes the (2, M) candidate arrays; ``t`` is the foot's distance along the chosen segment and
    ``d`` the signed lateral offset (left positive; on a vertex, the clamped foot, the sign comes from
    the chosen segment's lateral offset).
    """
    ux, uy = direction[..., 0], direction[..., 1]
    r = p - start
    rx, ry = r[..., 0], r[..., 1]
    along = rx * ux + ry * uy
    lateral = ux * ry - uy * rx
    lo = np.where(first, -np.inf, 0.0)
    hi = np.where(last, np.inf, length)
    t = np.minimum(np.maximum(along, lo), hi)
    gap = along - t
    dist2 = lateral * lateral + gap * gap
    take = (dist2[1] < dist2[0]).astype(np.intp)
    pick = (take, np.arange(len(take)))
    dd = np.sqrt(dist2[pick])
    return pick, t[pick], np.where(lateral[pick] >= 0.0, dd, -dd)


class ReferencePathError(ValueError):
    """A reference path cannot be built from the given points."""


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Angle(s) wrapped to [-pi, pi)."""
    a = np.asarray(angle, dtype=float)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class ReferencePath:
    """A polyline reference path with signed arc length relative to its conflict point.

    ``xy`` is cleaned on construction: consecutive duplicate points are dropped and segments longer
    than ``max_spacing`` are subdivided (geometry unchanged).  The instance is immutable: its arrays
    are read-only and attributes cannot be reassigned.

    Attributes:
        xy: (n, 2) vertices after cleaning.
        arclength: (n,) cumulative arc length from the first vertex (``arclength[0] == 0``).
        length: total length (m).
        s_origin: arc length of the conflict point from the first vertex; ``frenet`` returns
            ``arclength - s_origin`` so that ``s == 0`` at the conflict point.
        name: a label (e.g. ``"rule_50001/merging"``).
        lanelet_ids: the Lanelet2 lanelets the path was built from, in driving order (may be empty).
        half_width: half the width of the lane the path follows where it is widest (m; 0 if unknown): the
            path assignment judges vehicles by it (:func:`~cpt_predictor.scene.assignment.path_params`).

    """

    __slots__ = ("xy", "arclength", "length", "s_origin", "name", "lanelet_ids", "half_width", "_seg_vec", "_seg_len",
                 "_seg_dir", "_seg_heading", "_tree", "_xy_min", "_xy_max", "__weakref__")

    def __init__(
        self,
        xy: ArrayLike,
        s_origin: float = 0.0,
        name: str = "",
        lanelet_ids: tuple[int, ...] = (),
        *,
        max_spacing: float = DEFAULT_MAX_SPACING,
        half_width: float = 0.0,
    ) -> None:
        pts = np.asarray(xy, dtype=float)
        label = f"reference path {name!r}" if name else "reference path"
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ReferencePathError(f"{label}: xy must have shape (n, 2), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            raise ReferencePathError(f"{label}: point {bad} is not finite: {pts[bad].tolist()}")
        if not np.isfinite(s_origin):
            raise ReferencePathError(f"{label}: s_origin must be finite, got {s_origin}")
        if not max_spacing > 0:
            raise ReferencePathError(f"{label}: max_spacing must be > 0, got {max_spacing}")
        if len(pts) > 1:
            keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > DUPLICATE_TOLERANCE])
            pts = pts[keep]
        if len(pts) < 2:
            raise ReferencePathError(f"{label}: needs at least 2 distinct points, got {len(pts)}")
        pts = _densified(pts, max_spacing)
        seg_vec = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(seg_vec, axis=1)
        arclength = np.concatenate([[0.0], np.cumsum(seg_len)])
        seg_dir = seg_vec / seg_len[:, None]
        values = {
            "xy": pts,
            "arclength": arclength,
            "_seg_vec": seg_vec,
            "_seg_len": seg_len,
            "_seg_dir": seg_dir,
            "_seg_heading": np.arctan2(seg_dir[:, 1], seg_dir[:, 0]),
        }
        values["_xy_min"] = pts.min(axis=0)
        values["_xy_max"] = pts.max(axis=0)
        for key, arr in values.items():
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)
        object.__setattr__(self, "length", float(arclength[-1]))
        object.__setattr__(self, "s_origin", float(s_origin))
        object.__setattr__(self, "name", str(name))
        object.__setattr__(self, "lanelet_ids", tuple(int(i) for i in lanelet_ids))
        if not (np.isfinite(half_width) and half_width >= 0):
            raise ReferencePathError(f"{label}: half_width must be a finite number >= 0, got {half_width}")
        object.__setattr__(self, "half_width", float(half_width))
        object.__setattr__(self, "_tree", None)

    def __setattr__(self, key: str, value: object) -> None:
        raise AttributeError(f"ReferencePath is immutable (cannot set {key!r}); use with_origin() or a new path")

    def __repr__(self) -> str:
        return (f"ReferencePath(name={self.name!r}, n={len(self.xy)}, length={self.length:.2f}, "
                f"s_origin={self.s_origin:.2f}, lanelet_ids={self.lanelet_ids})")

    # ------------------------------------------------------------------ construction helpers
    def with_origin(self, s_origin: float, name: str | None = None) -> ReferencePath:
        """The same geometry with a different conflict-point arc length (and optionally name)."""
        return ReferencePath(self.xy, s_origin=s_origin, name=self.name if name is None else name,
                             lanelet_ids=self.lanelet_ids, max_spacing=np.inf, half_width=self.half_width)

    @property
    def s_start(self) -> float:
        """Signed s of the first vertex (``-s_origin``)."""
        return -self.s_origin

    @property
    def s_end(self) -> float:
        """Signed s of the last vertex (``length - s_origin``)."""
        return self.length - self.s_origin

    # ------------------------------------------------------------------ projection
    def frenet(self, xy: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Frenet coordinates ``(s, d)`` of points ``xy`` (shape ``(..., 2)``); each result has shape ``(...)``.

        ``s`` is the arc length of the foot point minus ``s_origin``; ``d`` the signed distance from the
        path (left positive).  Points before the start / past the end project onto the extended first /
        last segment (no clamping).  Non-finite points give NaN.
        """
        s, d, _ = self.project(xy)
        return s, d

    def project(
        self, xy: ArrayLike, max_distance: float = np.inf
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(s, d, path_heading)`` of points ``xy`` (shape ``(..., 2)``); see :meth:`frenet`.

        ``path_heading`` is the heading (rad) of the segment the point projects onto.  Points whose
        nearest path vertex is farther than ``max_distance`` are skipped (NaN results), which is much
        faster when most points are far from the path.
        """
        pts = np.asarray(xy, dtype=float)
        if pts.shape[-1:] != (2,):
            raise ValueError(f"{self._label()}: points must have shape (..., 2), got {pts.shape}")
        lead = pts.shape[:-1]
        flat = pts.reshape(-1, 2)
        out = np.full((3, len(flat)), np.nan)
        idx, vert = self.nearest_vertices(flat, max_distance)
        if len(idx):
            si, di, seg = self._project_near(flat[idx], vert)
            out[0, idx] = si
            out[1, idx] = di
            out[2, idx] = self._seg_heading[seg]
        s, d, h = out
        return s.reshape(lead), d.reshape(lead), h.reshape(lead)

    def segment_arrays(self) -> tuple[NDArray, NDArray, NDArray]:
        """``(direction (n-1, 2), length (n-1,), heading (n-1,))`` of the path's segments (read-only)."""
        return self._seg_dir, self._seg_len, self._seg_heading

    def nearest_vertices(self, flat: NDArray, max_distance: float = np.inf) -> tuple[NDArray, NDArray]:
        """``(idx, vert)``: the rows of points ``flat`` (M, 2) whose nearest path vertex is within
        ``max_distance`` (finite points only), and that vertex's index: what :meth:`project` projects."""
        if np.isfinite(max_distance):
            # cheap bounding-box rejection before the tree query (also rejects non-finite points)
            lo = self._xy_min - max_distance
            hi = self._xy_max + max_distance
            idx = np.flatnonzero(((flat >= lo) & (flat <= hi)).all(axis=1))
        else:
            idx = np.flatnonzero(np.isfinite(flat).all(axis=1))
        if not len(idx):
            return idx, np.zeros(0, dtype=np.intp)
        dist, vert = self._kdtree().query(flat[idx], k=1, distance_upper_bound=max_distance)
        near = np.isfinite(dist)
        if not near.all():
            idx, vert = idx[near], vert[near]
        return idx, vert

    def _project_near(self, p: NDArray, vert: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Project points onto the (up to) two segments adjacent to their nearest vertex.

        Both candidate segments are evaluated at once (rows 0 and 1); the second wins only if it is
        strictly closer.
        """
        nseg = len(self._seg_len)
        seg = np.stack([np.maximum(vert - 1, 0), np.minimum(vert, nseg - 1)])
        pick, t, d = feet_on_adjacent_segments(p, self.xy[seg], self._seg_dir[seg], self._seg_len[seg],
                                               seg == 0, seg == nseg - 1)
        seg = seg[pick]
        s = self.arclength[seg] + t - self.s_origin
        return s, d, seg

    def _kdtree(self):  # scipy.spatial.cKDTree
        tree = self._tree
        if tree is None:
            from scipy.spatial import cKDTree

            tree = cKDTree(self.xy)
            object.__setattr__(self, "_tree", tree)
        return tree

    # ------------------------------------------------------------------ evaluation at s
    def point_at(self, s: ArrayLike) -> NDArray[np.float64]:
        """Point(s) on the path at signed ``s`` (relative to the conflict point), shape ``(..., 2)``.

        Beyond the ends the first/last segment is extended linearly.
        """
        return self.cartesian(s, 0.0)

    def cartesian(self, s: ArrayLike, d: ArrayLike = 0.0) -> NDArray[np.float64]:
        """Inverse of :meth:`frenet` on the path's own segment: ``point_at(s) + d * left_normal``."""
        s_arr, d_arr = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(d, dtype=float))
        a = s_arr + self.s_origin
        seg = np.clip(np.searchsorted(self.arclength, a, side="right") - 1, 0, len(self._seg_len) - 1)
        t = a - self.arclength[seg]
        u = self._seg_dir[seg]
        normal = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        return self.xy[seg] + t[..., None] * u + d_arr[..., None] * normal

    def heading_at(self, s: ArrayLike) -> NDArray[np.float64]:
        """Path heading (rad, in [-pi, pi)) at signed ``s``.

        Interpolated linearly between segment midpoints (continuous along the path); constant beyond
        the first and last segment midpoints.
        """
        a = np.asarray(s, dtype=float) + self.s_origin
        mids = self.arclength[:-1] + 0.5 * self._seg_len
        unwrapped = np.unwrap(self._seg_heading)
        return wrap_angle(np.interp(a, mids, unwrapped))

    def _label(self) -> str:
        return f"reference path {self.name!r}" if self.name else "reference path"


def _densified(pts: NDArray, max_spacing: float) -> NDArray:
    """Insert points on segments longer than ``max_spacing`` (vertices kept; geometry unchanged)."""
    if not np.isfinite(max_spacing):
        return pts.copy()
    seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    pieces = np.maximum(1, np.ceil(seg_len / max_spacing - 1e-9).astype(int))
    if np.all(pieces == 1):
        return pts.copy()
    out = [pts[:1]]
    for i, k in enumerate(pieces):
        t = (np.arange(1, k + 1) / k)[:, None]
        out.append(pts[i] + t * (pts[i + 1] - pts[i]))
    return np.concatenate(out)
