"""Pure polyline geometry used to build reference paths: smoothing, cutting, straight extension, curvature."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.scene.reference_path import (
    DEFAULT_MAX_SPACING,
    DUPLICATE_TOLERANCE,
    ReferencePath,
    ReferencePathError,
    wrap_angle,
)

#: Largest Gaussian smoothing (m) tried to reach the minimum radius of curvature (more shrinks small rings a lot).
MAX_SMOOTHING = 6.0


def smooth_polyline(xy: ArrayLike, sigma: float, spacing: float = DEFAULT_MAX_SPACING) -> NDArray[np.float64]:
    """The polyline resampled every ``spacing`` m and smoothed with a Gaussian of ``sigma`` m along its length.

    Lanelet2 centerlines can kink by tens of degrees where lanelets join (e.g. the INTERACTION
    roundabout rings); on a kinked path the projection of a point on the inside of a kink jumps in
    ``s``.  The ends are padded by point reflection, so the end points and straight ends are kept.
    ``sigma == 0`` returns the resampled polyline.
    """
    from scipy.ndimage import gaussian_filter1d

    pts = np.asarray(xy, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ReferencePathError(f"polyline must have shape (n, 2), got {pts.shape}")
    if not (sigma >= 0 and spacing > 0):
        raise ReferencePathError(f"need sigma >= 0 and spacing > 0, got {sigma} and {spacing}")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > DUPLICATE_TOLERANCE])
    pts = pts[keep]
    if len(pts) < 2:
        raise ReferencePathError(f"polyline needs at least 2 distinct points, got {len(pts)}")
    arclen = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    n = max(2, int(np.ceil(arclen[-1] / spacing)) + 1)
    s = np.linspace(0.0, arclen[-1], n)
    res = np.column_stack([np.interp(s, arclen, pts[:, 0]), np.interp(s, arclen, pts[:, 1])])
    if sigma == 0 or n < 3:
        return res
    pad = min(n - 1, int(np.ceil(4.0 * sigma / spacing)))
    head = 2.0 * res[0] - res[pad:0:-1]
    tail = 2.0 * res[-1] - res[-2:-pad - 2:-1]
    smooth = gaussian_filter1d(np.vstack([head, res, tail]), sigma / spacing, axis=0, mode="nearest")
    return smooth[pad:pad + n]


def smoothed_for_projection(
    xy: NDArray, s_cp: float, point: NDArray, sigma: float, min_radius: float, keep: tuple[float, float]
) -> tuple[NDArray, float]:
    """Smoothed polyline (``smooth_polyline``) and the arc length of ``point``'s projection on it.

    ``sigma`` is increased (up to :data:`MAX_SMOOTHING`) until the radius of curvature of the part
    ``keep = (before, after)`` m around the point is at least ``min_radius``: then the projection of
    points up to ``min_radius`` inside a curve is continuous in s (on a sharper curve it jumps).
    """
    sig = sigma
    while True:
        smooth = smooth_polyline(xy, sig)
        s = _local_projection(smooth, s_cp, point, 4.0 * sig + 5.0)
        part = cut_polyline(smooth, s - keep[0], s + keep[1])
        if min_radius <= 0 or sig >= MAX_SMOOTHING or min_curvature_radius(part) >= min_radius:
            return smooth, s
        sig = min(MAX_SMOOTHING, sig * 1.25)


def _local_projection(xy: NDArray, s_near: float, point: NDArray, window: float) -> float:
    """Arc length of the projection of ``point`` on ``xy``, looked for within ``window`` m of ``s_near``."""
    lo = max(0.0, s_near - window)
    part = ReferencePath(cut_polyline(xy, lo, s_near + window))
    return float(part.frenet(point)[0]) + lo


def min_curvature_radius(xy: NDArray) -> float:
    """Smallest radius of curvature (m) of a polyline, from the heading change between its segments."""
    seg = np.diff(np.asarray(xy, dtype=float), axis=0)
    length = np.linalg.norm(seg, axis=1)
    seg, length = seg[length > 1e-9], length[length > 1e-9]
    if len(seg) < 2:
        return float("inf")
    turn = np.abs(wrap_angle(np.diff(np.arctan2(seg[:, 1], seg[:, 0]))))
    curvature = turn / (0.5 * (length[1:] + length[:-1]))
    k = float(curvature.max())
    return float("inf") if k == 0 else 1.0 / k


def cut_polyline(xy: NDArray, s_from: float, s_to: float) -> NDArray:
    """The part of polyline ``xy`` between arc lengths ``s_from`` and ``s_to`` (clipped to the polyline)."""
    xy = np.asarray(xy, dtype=float)
    arclen = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    s_from, s_to = max(0.0, s_from), min(float(arclen[-1]), s_to)
    inner = (arclen > s_from) & (arclen < s_to)
    ends = np.stack([np.interp([s_from, s_to], arclen, xy[:, 0]), np.interp([s_from, s_to], arclen, xy[:, 1])], axis=1)
    return np.vstack([ends[:1], xy[inner], ends[1:]])


#: The straight extension before a path's start follows its first segment, unless that deviates by more
#: than EXTENSION_MAX_DEVIATION (rad) from the chord over the first EXTENSION_DIRECTION_SPAN m: then the chord
#: (a hand-drawn stub lanelet at a map's edge, as the west entry of DR_USA_Roundabout_EP, starts with a
#: short segment 35 degrees off the road).
EXTENSION_DIRECTION_SPAN = 3.0
EXTENSION_MAX_DEVIATION = np.radians(10.0)


def start_direction(xy: NDArray) -> NDArray:
    """Unit direction in which a polyline starts (see :data:`EXTENSION_DIRECTION_SPAN`)."""
    xy = np.asarray(xy, dtype=float)
    u = xy[1] - xy[0]
    u = u / np.linalg.norm(u)
    arclen = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    span = min(EXTENSION_DIRECTION_SPAN, float(arclen[-1]))
    end = np.array([np.interp(span, arclen, xy[:, 0]), np.interp(span, arclen, xy[:, 1])])
    chord = end - xy[0]
    n = float(np.linalg.norm(chord))
    if n > 1e-9 and float(np.dot(u, chord / n)) < np.cos(EXTENSION_MAX_DEVIATION):
        return chord / n
    return u


def extended_straight(xy: NDArray, s_cp: float, before: float, after: float) -> tuple[NDArray, float]:
    """``(xy, s_cp)`` extended straight to cover ``before`` m before and ``after`` m past arc length ``s_cp``.

    The first / last segment is prolonged; ``s_cp`` is shifted by what was added at the start.
    """
    xy = np.asarray(xy, dtype=float)
    length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    if s_cp < before:
        u = start_direction(xy)
        ext = before - s_cp
        xy = np.vstack([xy[0] - ext * u, xy])
        s_cp += ext
        length += ext
    if length - s_cp < after:
        u = xy[-1] - xy[-2]
        u = u / np.linalg.norm(u)
        xy = np.vstack([xy, xy[-1] + (after - (length - s_cp)) * u])
    return xy, s_cp
