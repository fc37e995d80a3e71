"""Where two centerlines meet: the conflict point of a merging and a circulating polyline, and stop lines.

The conflict point (:func:`conflict_point`) is the first point along the merging polyline where the
two lines cross or touch; lines that never touch but run together (within ``merge_tolerance`` for
at least ``merge_length``) meet where that merge starts.  :func:`first_conflict` does the same
against several circulating pieces (the branches of a map's routing graph).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.scene.reference_path import ReferencePath

#: Distance (m) under which two centerlines count as merged (:func:`conflict_point`).
DEFAULT_MERGE_TOLERANCE = 0.1
#: Length (m) along the merging path over which they must stay that close to count as a merge.
DEFAULT_MERGE_LENGTH = 2.0
#: Spacing (m) at which the merging path is sampled to detect merges.
_MERGE_SAMPLING = 0.25


class ConflictGeometry(NamedTuple):
    """Where a merging polyline first meets a circulating one."""

    point: NDArray[np.float64]  # (2,)
    s_merging: float  # arc length from the merging polyline's first point
    s_circulating: float  # arc length from the circulating polyline's first point (plus the piece offset)
    kind: str  # "crossing" (the lines cross or touch) or "merge" (they run together)
    piece: int  # index of the circulating piece the point lies on


def conflict_point(
    merging_xy: ArrayLike,
    circulating_xy: ArrayLike,
    merge_tolerance: float = DEFAULT_MERGE_TOLERANCE,
    merge_length: float = DEFAULT_MERGE_LENGTH,
) -> ConflictGeometry | None:
    """First point along ``merging_xy`` where it meets ``circulating_xy`` (both (n, 2) polylines), or None.

    "Meets" is the first crossing or touching of the two lines, unless the merging line earlier (by
    more than ``merge_length``) comes within ``merge_tolerance`` of the circulating line and stays that
    close for at least ``merge_length`` (or up to its end): then the start of that merge.  (Lines that
    approach each other at a shallow angle come within the tolerance shortly before they touch; the
    touch is the conflict point then.)
    """
    return first_conflict(merging_xy, [(circulating_xy, 0.0)], merge_tolerance, merge_length)


def first_conflict(
    merging_xy: ArrayLike,
    circulating_pieces: Sequence[tuple[ArrayLike, float]],
    merge_tolerance: float = DEFAULT_MERGE_TOLERANCE,
    merge_length: float = DEFAULT_MERGE_LENGTH,
) -> ConflictGeometry | None:
    """:func:`conflict_point` against the union of several circulating polylines ``(xy, s_offset)``.

    ``s_circulating`` of the result is the piece's ``s_offset`` plus the arc length within the piece.
    Among equally early points (along the merging line) the one with the smallest ``s_circulating`` wins.
    """
    a = _clean_polyline(np.asarray(merging_xy, dtype=float))
    if len(a) < 2:
        return None
    a_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(a, axis=0), axis=1))])
    seg_q, seg_s, seg_s0, seg_piece = [], [], [], []
    for k, (xy, s0) in enumerate(circulating_pieces):
        b = _clean_polyline(np.asarray(xy, dtype=float))
        if len(b) < 2:
            continue
        b_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(b, axis=0), axis=1))])
        seg_q.append(b[:-1])
        seg_s.append(np.diff(b, axis=0))
        seg_s0.append(b_len[:-1] + float(s0))
        seg_piece.append(np.full(len(b) - 1, k))
    if not seg_q:
        return None
    q = np.concatenate(seg_q)
    sv = np.concatenate(seg_s)
    q_s0 = np.concatenate(seg_s0)
    q_piece = np.concatenate(seg_piece)
    order = np.argsort(q_s0, kind="stable")
    q, sv, q_s0, q_piece = q[order], sv[order], q_s0[order], q_piece[order]
    q_len = np.linalg.norm(sv, axis=1)

    best: tuple[float, float, NDArray, str, int] | None = None
    hit = _first_crossing(a, a_len, q, sv, q_len, q_s0)
    if hit is not None:
        s_a, s_b, idx = hit
        best = (s_a, s_b, _point_on(a, a_len, s_a), "crossing", int(q_piece[idx]))
    merge = _first_merge(a, a_len, q, sv, q_len, merge_tolerance, merge_length)
    # a merge that starts shortly before the lines touch is just the approach to the touch: keep the touch
    if merge is not None and (best is None or merge < best[0] - merge_length):
        pt = _point_on(a, a_len, merge)
        dist, s_b, idx = _nearest_on_segments(pt[None], q, sv, q_len, q_s0)
        best = (merge, float(s_b[0]), pt, "merge", int(q_piece[idx[0]]))
    if best is None:
        return None
    s_a, s_b, pt, kind, piece = best
    if kind == "crossing":
        # a touch followed by running together is a merge
        ahead = _point_on(a, a_len, np.minimum(a_len[-1], s_a + np.linspace(0.0, merge_length, 9)))
        dist, _, _ = _nearest_on_segments(ahead, q, sv, q_len, q_s0)
        if np.all(dist <= merge_tolerance) and s_a < a_len[-1]:
            kind = "merge"
    return ConflictGeometry(np.asarray(pt, dtype=float), float(s_a), float(s_b), kind, piece)


def _clean_polyline(pts: NDArray) -> NDArray:
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"polyline must have shape (n, 2), got {pts.shape}")
    if len(pts) < 2:
        return pts
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    return pts[keep]


def _point_on(a: NDArray, a_len: NDArray, s: ArrayLike) -> NDArray:
    s = np.asarray(s, dtype=float)
    return np.stack([np.interp(s, a_len, a[:, 0]), np.interp(s, a_len, a[:, 1])], axis=-1)


def _first_crossing(a, a_len, q, sv, q_len, q_s0):
    """(s_a, s_b, segment index) of the first crossing/touch of polyline ``a`` with segments (q, sv)."""
    p = a[:-1]
    r = np.diff(a, axis=0)
    r_len = np.linalg.norm(r, axis=1)
    best = None
    chunk = max(1, 2_000_000 // max(1, len(q)))
    for start in range(0, len(p), chunk):
        pp, rr, rl = p[start:start + chunk], r[start:start + chunk], r_len[start:start + chunk]
        qp = q[None, :, :] - pp[:, None, :]
        denom = rr[:, None, 0] * sv[None, :, 1] - rr[:, None, 1] * sv[None, :, 0]
        num_t = qp[..., 0] * sv[None, :, 1] - qp[..., 1] * sv[None, :, 0]
        num_u = qp[..., 0] * rr[:, None, 1] - qp[..., 1] * rr[:, None, 0]
        ok = np.abs(denom) > 1e-12 * rl[:, None] * q_len[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(ok, num_t / denom, np.nan)
            u = np.where(ok, num_u / denom, np.nan)
        eps_t = 1e-9 / np.maximum(rl[:, None], 1e-12)
        eps_u = 1e-9 / np.maximum(q_len[None, :], 1e-12)
        hit = ok & (t >= -eps_t) & (t <= 1 + eps_t) & (u >= -eps_u) & (u <= 1 + eps_u)
        if not hit.any():
            continue
        i, j = np.nonzero(hit)
        s_a = a_len[start + i] + np.clip(t[i, j], 0, 1) * rl[i]
        s_b = q_s0[j] + np.clip(u[i, j], 0, 1) * q_len[j]
        order = np.lexsort((s_b, s_a))
        k = order[0]
        best = (float(s_a[k]), float(s_b[k]), int(j[k]))
        break  # chunks are in order along a: the first chunk with a hit holds the first hit
    return best


def _nearest_on_segments(pts, q, sv, q_len, q_s0):
    """Distance of each point to the union of clamped segments, the s there, and the segment index."""
    rel = pts[:, None, :] - q[None, :, :]
    t = np.clip((rel[..., 0] * sv[None, :, 0] + rel[..., 1] * sv[None, :, 1]) / (q_len[None, :] ** 2), 0.0, 1.0)
    foot = q[None] + t[..., None] * sv[None]
    dist = np.linalg.norm(pts[:, None, :] - foot, axis=2)
    j = np.argmin(dist, axis=1)  # segments are sorted by s: ties go to the smallest s
    rows = np.arange(len(pts))
    return dist[rows, j], q_s0[j] + t[rows, j] * q_len[j], j


def _first_merge(a, a_len, q, sv, q_len, tol, merge_length):
    """Arc length along ``a`` from which it stays within ``tol`` of the segments for ``merge_length``."""
    n = max(2, int(np.ceil(a_len[-1] / _MERGE_SAMPLING)) + 1)
    s = np.linspace(0.0, a_len[-1], n)
    pts = _point_on(a, a_len, s)
    dist = np.empty(n)
    chunk = max(1, 2_000_000 // max(1, len(q)))
    for start in range(0, n, chunk):
        dist[start:start + chunk] = _nearest_on_segments(pts[start:start + chunk], q, sv, q_len, np.zeros(len(q)))[0]
    near = dist <= tol
    if not near.any():
        return None
    # runs of consecutive near samples
    edges = np.diff(np.concatenate([[0], near.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    for i0, i1 in zip(starts, ends, strict=True):
        if s[i1] - s[i0] >= merge_length - 1e-9 or i1 == n - 1:
            if i0 == 0:
                return 0.0
            # interpolate where the distance falls to tol between samples i0-1 and i0
            d0, d1 = dist[i0 - 1], dist[i0]
            f = (d0 - tol) / (d0 - d1) if d0 != d1 else 1.0
            return float(s[i0 - 1] + np.clip(f, 0.0, 1.0) * (s[i0] - s[i0 - 1]))
    return None


def line_crossing_s(path: ReferencePath, line_xy: ArrayLike) -> float | None:
    """Signed s on ``path`` where a polyline (of at least 2 points) crosses it first along the line, or None."""
    line = _clean_polyline(np.asarray(line_xy, dtype=float))
    if len(line) < 2:
        return None
    line_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    q = path.xy[:-1]
    sv = np.diff(path.xy, axis=0)
    q_len = np.linalg.norm(sv, axis=1)
    hit = _first_crossing(line, line_len, q, sv, q_len, path.arclength[:-1])
    return None if hit is None else hit[1] - path.s_origin


def stop_line_position(path: ReferencePath, stop_line_xy: ArrayLike) -> float:
    """Signed s on ``path`` of a stop line (polyline): where it crosses the path, else its nearest point."""
    line = _clean_polyline(np.asarray(stop_line_xy, dtype=float))
    if len(line) == 1:
        return float(path.frenet(line[0])[0])
    crossing = line_crossing_s(path, line)
    if crossing is not None:
        return crossing
    s, d = path.frenet(line)
    return float(s[np.argmin(np.abs(d))])
