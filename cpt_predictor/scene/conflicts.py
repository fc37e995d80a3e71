"""Conflict zones: a merging and a circulating reference path and the point where they meet.

A :class:`ConflictZone` pairs the MERGING path (driven by the target, which yields by rule) with the
CIRCULATING path (the interacting vehicle, which has right of way).  Both paths have ``s == 0`` at the
conflict point (the paper's shared zero, Fig. 5).  Zones come from three sources:

* :func:`conflicts_from_map`: the RightOfWay regulatory elements of a Lanelet2 map;
* :func:`conflicts_from_yaml`: explicit lanelet-ID sequences (needs the map) or plain polylines.

The conflict point of two centerlines (:func:`conflict_point`) is the first point along the merging
path where the two paths cross or touch; paths that never touch but run together (within
``merge_tolerance`` for at least ``merge_length``) meet where that merge starts.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.scene.reference_path import ReferencePath
from cpt_predictor.scene.routes import PathExit

Role = Literal["merging", "circulating"]
#: The two paths of a zone, in the order the scene lists them.
ROLES: tuple[Role, Role] = ("merging", "circulating")


def path_key(zone_id: str, role: Role) -> str:
    """Key (and name) of a zone's path: ``"<zone id>/<role>"``, e.g. ``rule_50001/merging``."""
    return f"{zone_id}/{role}"

#: Distance (m) under which two centerlines count as merged (:func:`conflict_point`).
DEFAULT_MERGE_TOLERANCE = 0.1
#: Length (m) along the merging path over which they must stay that close to count as a merge.
DEFAULT_MERGE_LENGTH = 2.0
#: Default coverage of the reference paths built from a map (m of path before/after the conflict point).
DEFAULT_BEFORE_MERGING = 40.0
DEFAULT_BEFORE_CIRCULATING = 60.0
DEFAULT_AFTER = 20.0
#: How far (m) past the yield / right-of-way lanelet the successors are searched for the conflict point.
DEFAULT_SEARCH_AHEAD = 30.0
#: Gaussian smoothing (m) of reference paths built from Lanelet2 centerlines (which kink where lanelets join).
DEFAULT_SMOOTHING = 2.0
#: ... increased until the paths' radius of curvature is at least this (m): the projection of points up to
#: this far inside a curve is then continuous in s (vehicles in the wide FT ring drive ~6-7 m inside its centerline).
DEFAULT_MIN_RADIUS = 8.0
#: Spacing (m) at which the merging path is sampled to detect merges.
_MERGE_SAMPLING = 0.25


class ConflictError(ValueError):
    """A conflict zone cannot be built (bad YAML, paths that never meet, ...); the message says where."""

    user_facing = True


class SceneWarning(UserWarning):
    """Something in a map or scene file was skipped (e.g. a rule whose paths never meet)."""


@dataclass(frozen=True, eq=False)
class ConflictZone:
    """A merging path, a circulating path, and their conflict point (``s == 0`` on both).

    Attributes:
        id: zone name, e.g. ``"rule_50001"``.
        merging: the target's path (yields by rule).
        circulating: the interacting vehicle's path (right of way).
        point: (2,) conflict point.
        stop_line_s: signed s (<= 0) of the stop line on the merging path, if known.
        rule_id: id of the RightOfWay regulatory element the zone comes from, if any.
        circulating_exits: where the circulating path can be left before the conflict point
            (:func:`cpt_predictor.scene.routes.scene_exits`; set by :meth:`Scene.from_map`).

    """

    id: str
    merging: ReferencePath
    circulating: ReferencePath
    point: np.ndarray
    stop_line_s: float | None = None
    rule_id: int | None = None
    circulating_exits: tuple[PathExit, ...] = ()

    def __post_init__(self) -> None:
        pt = np.asarray(self.point, dtype=float).reshape(-1)
        if pt.shape != (2,) or not np.all(np.isfinite(pt)):
            raise ConflictError(f"zone {self.id!r}: point must be 2 finite numbers, got {self.point!r}")
        pt.setflags(write=False)
        object.__setattr__(self, "point", pt)
        if self.stop_line_s is not None:
            s = float(self.stop_line_s)
            if not np.isfinite(s) or s > 0:
                raise ConflictError(
                    f"zone {self.id!r}: stop_line_s must be a finite number <= 0, got {self.stop_line_s!r}"
                )
            object.__setattr__(self, "stop_line_s", s)

    def path(self, role: Role) -> ReferencePath:
        """The path of ``role`` (``"merging"`` or ``"circulating"``)."""
        if role == "merging":
            return self.merging
        if role == "circulating":
            return self.circulating
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")

    def coverage(self) -> dict[str, float]:
        """Metres of each path before (``*_before``) and after (``*_after``) the conflict point."""
        return {
            "merging_before": self.merging.s_origin,
            "merging_after": self.merging.s_end,
            "circulating_before": self.circulating.s_origin,
            "circulating_after": self.circulating.s_end,
        }


class ConflictGeometry(NamedTuple):
    """Where a merging polyline first meets a circulating one."""

    point: NDArray[np.float64]  # (2,)
    s_merging: float  # arc length from the merging polyline's first point
    s_circulating: float  # arc length from the circulating polyline's first point (plus the piece offset)
    kind: str  # "crossing" (the lines cross or touch) or "merge" (they run together)
    piece: int  # index of the circulating piece the point lies on


# ---------------------------------------------------------------------------------------------------------------
# geometry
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


def stop_line_position(path: ReferencePath, stop_line_xy: ArrayLike) -> float:
    """Signed s on ``path`` of a stop line (polyline): where it crosses the path, else its nearest point."""
    line = _clean_polyline(np.asarray(stop_line_xy, dtype=float))
    if len(line) == 1:
        return float(path.frenet(line[0])[0])
    line_len = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    q = path.xy[:-1]
    sv = np.diff(path.xy, axis=0)
    q_len = np.linalg.norm(sv, axis=1)
    hit = _first_crossing(line, line_len, q, sv, q_len, path.arclength[:-1])
    if hit is not None:
        return hit[1] - path.s_origin
    s, d = path.frenet(line)
    return float(s[np.argmin(np.abs(d))])


# ---------------------------------------------------------------------------------------------------------------
# zones from explicit paths
def zone_from_polylines(
    zone_id: str,
    merging_xy: ArrayLike,
    circulating_xy: ArrayLike,
    *,
    conflict_xy: ArrayLike | None = None,
    stop_line_s: float | None = None,
    rule_id: int | None = None,
    merging_lanelets: tuple[int, ...] = (),
    circulating_lanelets: tuple[int, ...] = (),
    merge_tolerance: float = DEFAULT_MERGE_TOLERANCE,
    merge_length: float = DEFAULT_MERGE_LENGTH,
    smoothing: float = 0.0,
    min_radius: float = DEFAULT_MIN_RADIUS,
) -> ConflictZone:
    """A zone from two polylines; the conflict point is computed (:func:`conflict_point`) unless given.

    With ``conflict_xy`` the origin of each path is the projection of that point onto it.  With
    ``smoothing`` > 0 (m) the conflict point is found on the given polylines, then both paths are
    smoothed (:func:`~cpt_predictor.scene.polylines.smoothed_for_projection`, up to a radius of
    curvature of ``min_radius``) and their origins are the projections of that point onto them.
    """
    m = ReferencePath(merging_xy, name=path_key(zone_id, "merging"), lanelet_ids=merging_lanelets)
    c = ReferencePath(circulating_xy, name=path_key(zone_id, "circulating"), lanelet_ids=circulating_lanelets)
    if smoothing > 0:
        from cpt_predictor.scene.polylines import smoothed_for_projection

        if conflict_xy is None:
            geo = conflict_point(m.xy, c.xy, merge_tolerance, merge_length)
            if geo is None:
                raise ConflictError(_never_meet(zone_id, merge_tolerance, merge_length))
            conflict_xy = geo.point
        pt = np.asarray(conflict_xy, dtype=float).reshape(-1)
        paths = []
        for p in (m, c):
            s0 = float(p.frenet(pt)[0]) + p.s_origin
            xy, _ = smoothed_for_projection(p.xy, s0, pt, smoothing, min_radius, (s0, p.length - s0))
            paths.append(ReferencePath(xy, name=p.name, lanelet_ids=p.lanelet_ids))
        m, c = paths
    if conflict_xy is not None:
        pt = np.asarray(conflict_xy, dtype=float).reshape(-1)
        if pt.shape != (2,) or not np.all(np.isfinite(pt)):
            raise ConflictError(f"zone {zone_id!r}: conflict point must be [x, y], got {conflict_xy!r}")
        sm = float(m.frenet(pt)[0])
        sc = float(c.frenet(pt)[0])
    else:
        geo = conflict_point(m.xy, c.xy, merge_tolerance, merge_length)
        if geo is None:
            raise ConflictError(_never_meet(zone_id, merge_tolerance, merge_length))
        pt, sm, sc = geo.point, geo.s_merging, geo.s_circulating
    return ConflictZone(
        id=zone_id,
        merging=m.with_origin(sm),
        circulating=c.with_origin(sc),
        point=pt,
        stop_line_s=stop_line_s,
        rule_id=rule_id,
    )


def _never_meet(zone_id: str, merge_tolerance: float, merge_length: float) -> str:
    return (f"zone {zone_id!r}: the merging and circulating paths never meet (no crossing, and never within "
            f"{merge_tolerance} m for {merge_length} m); give the conflict point explicitly")


def conflicts_from_yaml(path: str | os.PathLike[str], lanelet_map=None) -> list[ConflictZone]:
    """Zones from a YAML file of explicit paths.

    Format::

        zones:
          - id: north_entry              # unique
            merging: {lanelets: [30011, 30016, 30015]}     # or {polyline: [[x, y], ...]}
            circulating: {polyline: [[0, 0], [10, 0], [20, 0]]}
            stop_line_s: -3.0            # optional, <= 0
            conflict_point: [x, y]       # optional; computed from the paths when absent
            smoothing: 2.0               # optional Gaussian smoothing (m); default 0 for polylines,
                                         # DEFAULT_SMOOTHING when a path comes from lanelets

    Lanelet sequences need ``lanelet_map`` and must be consecutive (each centerline starts where the
    previous one ends).  Errors name the file and the key (``zones[1].merging.lanelets``).
    """
    import yaml

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConflictError(f"{p}: cannot read scene file: {exc}") from exc
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConflictError(f"{p}: not valid YAML: {exc}") from exc
    return conflicts_from_dict(doc, lanelet_map, source=str(p))


def conflicts_from_dict(doc: object, lanelet_map=None, source: str = "<scene>") -> list[ConflictZone]:
    """Zones from the parsed YAML document of :func:`conflicts_from_yaml`."""
    if not isinstance(doc, Mapping) or "zones" not in doc:
        raise ConflictError(f"{source}: expected a mapping with a 'zones' list")
    unknown = set(doc) - {"zones", "map", "origin"}
    if unknown:
        raise ConflictError(f"{source}: unknown top-level key(s) {sorted(unknown)} (allowed: zones, map, origin)")
    zones_doc = doc["zones"]
    if not isinstance(zones_doc, list) or not zones_doc:
        raise ConflictError(f"{source}: 'zones' must be a non-empty list")
    zones: list[ConflictZone] = []
    seen: set[str] = set()
    for i, z in enumerate(zones_doc):
        key = f"zones[{i}]"
        if not isinstance(z, Mapping):
            raise ConflictError(f"{source}: {key} must be a mapping, got {type(z).__name__}")
        unknown = set(z) - {"id", "merging", "circulating", "stop_line_s", "conflict_point", "rule_id", "smoothing"}
        if unknown:
            raise ConflictError(f"{source}: {key}: unknown key(s) {sorted(unknown)}")
        for req in ("id", "merging", "circulating"):
            if req not in z:
                raise ConflictError(f"{source}: {key}: missing key '{req}'")
        zid = z["id"]
        if not isinstance(zid, (str, int)) or isinstance(zid, bool) or str(zid) == "":
            raise ConflictError(f"{source}: {key}.id must be a non-empty string, got {zid!r}")
        zid = str(zid)
        if zid in seen:
            raise ConflictError(f"{source}: {key}.id {zid!r} is used twice")
        seen.add(zid)
        paths = {}
        for role in ROLES:
            paths[role] = _path_spec(z[role], f"{key}.{role}", source, lanelet_map)
        stop = z.get("stop_line_s")
        if stop is not None:
            if isinstance(stop, bool) or not isinstance(stop, (int, float)) or not np.isfinite(stop) or stop > 0:
                raise ConflictError(f"{source}: {key}.stop_line_s must be a number <= 0, got {stop!r}")
        cp = z.get("conflict_point")
        if cp is not None:
            cp = _xy_list(cp, f"{key}.conflict_point", source, single=True)
        smoothing = z.get("smoothing")
        if smoothing is None:
            smoothing = DEFAULT_SMOOTHING if (paths["merging"][1] or paths["circulating"][1]) else 0.0
        elif isinstance(smoothing, bool) or not isinstance(smoothing, (int, float)) or not 0 <= smoothing < 50:
            raise ConflictError(f"{source}: {key}.smoothing must be a number in [0, 50) m, got {smoothing!r}")
        rule = z.get("rule_id")
        if rule is not None and (isinstance(rule, bool) or not isinstance(rule, int)):
            raise ConflictError(f"{source}: {key}.rule_id must be an integer, got {rule!r}")
        try:
            zones.append(zone_from_polylines(
                zid, paths["merging"][0], paths["circulating"][0], conflict_xy=cp,
                stop_line_s=None if stop is None else float(stop), rule_id=rule,
                merging_lanelets=paths["merging"][1], circulating_lanelets=paths["circulating"][1],
                smoothing=float(smoothing),
            ))
        except ValueError as exc:
            raise ConflictError(f"{source}: {key}: {exc}") from exc
    return zones


def _path_spec(spec: object, key: str, source: str, lanelet_map) -> tuple[NDArray, tuple[int, ...]]:
    if not isinstance(spec, Mapping) or len(spec) != 1 or next(iter(spec)) not in ("lanelets", "polyline"):
        raise ConflictError(f"{source}: {key} must be a mapping with exactly one of 'lanelets' or 'polyline'")
    kind, value = next(iter(spec.items()))
    if kind == "polyline":
        xy = _xy_list(value, f"{key}.polyline", source)
        if len(np.unique(xy, axis=0)) < 2:
            raise ConflictError(f"{source}: {key}.polyline needs at least 2 distinct points")
        return xy, ()
    if lanelet_map is None:
        raise ConflictError(f"{source}: {key}.lanelets needs a Lanelet2 map (give the map path)")
    if not isinstance(value, list) or not value or not all(isinstance(v, int) and not isinstance(v, bool)
                                                           for v in value):
        raise ConflictError(f"{source}: {key}.lanelets must be a non-empty list of lanelet ids, got {value!r}")
    from cpt_predictor.scene.lanelet_paths import LaneletPathError, chain_xy, lanelets_by_id

    try:
        lanelets = lanelets_by_id(lanelet_map, value)
        return chain_xy(lanelets), tuple(value)
    except LaneletPathError as exc:
        raise ConflictError(f"{source}: {key}.lanelets: {exc}") from exc


def _xy_list(value: object, key: str, source: str, single: bool = False) -> NDArray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConflictError(f"{source}: {key} must be {'[x, y]' if single else 'a list of [x, y]'}: {exc}") from exc
    shape_ok = arr.shape == (2,) if single else (arr.ndim == 2 and arr.shape[1] == 2 and len(arr) >= 2)
    if not shape_ok:
        want = "[x, y]" if single else "a list of at least 2 [x, y] pairs"
        raise ConflictError(f"{source}: {key} must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConflictError(f"{source}: {key} contains a non-finite number")
    return arr


# ---------------------------------------------------------------------------------------------------------------
# zones from a Lanelet2 map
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
    :func:`~cpt_predictor.scene.lanelet_paths.smoothed_for_projection`) and cut to
    exactly ``before`` / ``after`` m around the conflict point; ``point`` is the conflict point of the
    unsmoothed centerlines and ``s = 0`` on each path is its projection.  The zone id is
    ``rule_<id>``, or ``rule_<id>_<yield>_<row>`` when a rule has several pairs.  Pairs whose paths
    never meet within ``search_ahead`` are skipped with a :class:`SceneWarning`.  A yield lanelet
    whose successors fan out into branches that none of its zones' merging paths follows to the
    conflict point (a right-turn lane straight into the outer ring lane) gets, per such branch and
    right-of-way lanelet whose paths meet, a zone ``rule_<id>_<yield>_<row>_<branch>`` of its own.
    On a ring too small for ``before_circulating + after`` the circulating path follows the ring past
    the conflict point and starts where its part before the conflict point would come within
    :data:`~cpt_predictor.scene.lanelet_paths.SELF_OVERLAP_CLEARANCE` of that part.
    """
    from cpt_predictor.scene.lanelet_paths import zones_from_right_of_way

    return zones_from_right_of_way(
        lanelet_map,
        before_merging=before_merging,
        before_circulating=before_circulating,
        after=after,
        search_ahead=search_ahead,
        merge_tolerance=merge_tolerance,
        merge_length=merge_length,
        extend=extend,
        smoothing=smoothing,
        min_radius=min_radius,
    )
