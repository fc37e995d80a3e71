"""Build the predictor core for a scene's conflict zones (the glue between scene and predictor).

* :class:`BatchPathTracker`: the online assignment of many objects to one reference path per
  frame, vectorized over objects; the same Schmitt trigger as
  :func:`cpt_predictor.scene.assignment.assign_along_track` (on = enter or (was on and stay)).
* :class:`PathGroup`: several :class:`BatchPathTracker` updated together, one vectorized pass over
  all their paths per frame (the same numbers as updating each on its own, with less overhead);
* :func:`predictor_for_zones`: a :class:`~cpt_predictor.online.predictor.Predictor` with two trackers
  per zone (merging and circulating path), all in one group.
* :func:`track_assignments`: the offline equivalent over a whole track table at once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cpt_predictor.data.cases import CaseParams
from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.online.predictor import Predictor, PredictorConfig, ZonePaths
from cpt_predictor.scene.assignment import AssignmentParams, assignment_conditions, path_params
from cpt_predictor.scene.conflicts import ROLES, ConflictZone, path_key
from cpt_predictor.scene.reference_path import ReferencePath, feet_on_adjacent_segments, wrap_angle


class BatchPathTracker:
    """Many objects on one path, one frame at a time (see :class:`cpt_predictor.online.predictor.PathTracker`)."""

    def __init__(self, path: ReferencePath, params: AssignmentParams | None = None) -> None:
        """Tracker of ``path`` with the assignment tolerances ``params``."""
        self.path = path
        self.params = params or AssignmentParams()
        self.on: dict[str, bool] = {}
        #: The :class:`PathGroup` this tracker is updated with (None: on its own).
        self.group: PathGroup | None = None

    def update(self, ids: list[str], xy: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(on, s, d) for the next sample of each object."""
        enter, stay, s, d = assignment_conditions(self.path, xy, heading, self.params)
        was = np.fromiter((self.on.get(i, False) for i in ids), dtype=bool, count=len(ids))
        on = enter | (was & stay)
        for i, o in zip(ids, on, strict=True):
            self.on[i] = bool(o)
        return on, s, d

    def forget(self, object_id: str) -> None:
        """Drop one object's state."""
        self.on.pop(object_id, None)

    def reset(self) -> None:
        """Drop every object's state."""
        self.on.clear()


class PathGroup:
    """Several path trackers updated in one pass: :meth:`update` = each tracker's ``update``, vectorized over paths.

    The nearest-vertex search stays one KD-tree query per path (on the points inside the path's
    bounding box); the projection onto the two segments next to that vertex, the tolerance tests
    and the hysteresis run once for all (path, point) pairs, with the same operations per element
    as :meth:`ReferencePath.project` and :func:`~cpt_predictor.scene.assignment.assignment_conditions`, so the
    results are bit-identical.  The trackers keep their own state (``forget``/``reset`` unchanged).
    """

    def __init__(self, trackers: dict[str, BatchPathTracker]) -> None:
        """The group of ``trackers`` (path key -> tracker); :meth:`join` makes it theirs."""
        self.keys = list(trackers)
        self.trackers = [trackers[k] for k in self.keys]
        paths = [tr.path for tr in self.trackers]
        params = [path_params(tr.path, tr.params) for tr in self.trackers]
        nvert = np.array([len(p.xy) for p in paths], dtype=np.intp)
        self._vert_off = np.r_[0, np.cumsum(nvert)[:-1]].astype(np.intp)
        self._seg_off = self._vert_off - np.arange(len(paths), dtype=np.intp)  # n - 1 segments per path
        self._nseg = nvert - 1
        cat = np.concatenate
        if paths:
            self._xy = cat([p.xy for p in paths])
            self._arclength = cat([p.arclength for p in paths])
            self._seg_dir = cat([p._seg_dir for p in paths])
            self._seg_len = cat([p._seg_len for p in paths])
            self._seg_heading = cat([p._seg_heading for p in paths])
        self._s_origin = np.array([p.s_origin for p in paths], dtype=float)
        radius = np.array([q.search_radius for q in params], dtype=float)
        self._radius = radius
        self._lo = np.array([p._xy_min - r for p, r in zip(paths, radius, strict=True)]).reshape(-1, 2)
        self._hi = np.array([p._xy_max + r for p, r in zip(paths, radius, strict=True)]).reshape(-1, 2)
        self._s_min = np.array([p.s_start - q.end_margin for p, q in zip(paths, params, strict=True)], dtype=float)
        self._s_max = np.array([p.s_end + q.end_margin for p, q in zip(paths, params, strict=True)], dtype=float)
        self._tol = {name: np.array([getattr(q, name) for q in params], dtype=float)
                     for name in ("lateral_tol", "heading_tol", "lateral_tol_exit", "heading_tol_exit")}
        self._lo, self._hi = self._lo[:, None], self._hi[:, None]  # (P, 1, 2) against points (n, 2)
        self._bounded = [bool(np.isfinite(r)) for r in radius]
        self._trees: list | None = None

    @classmethod
    def join(cls, trackers: dict[str, BatchPathTracker]) -> PathGroup:
        """Group ``trackers`` and set each one's ``group`` to it: the predictor then updates them in one pass."""
        group = cls(trackers)
        for tracker in group.trackers:
            tracker.group = group
        return group

    def update(self, ids: list[str], xy: np.ndarray, heading: np.ndarray
               ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per path key: (on (n,), s (n,), d (n,)) for the next sample of each object, as each tracker's ``update``."""
        n_paths, n = len(self.keys), len(ids)
        flat = np.asarray(xy, dtype=float).reshape(-1, 2)
        h = np.asarray(heading, dtype=float)
        s = np.full((n_paths, n), np.nan)
        d = np.full((n_paths, n), np.nan)
        enter = np.zeros((n_paths, n), dtype=bool)
        stay = np.zeros((n_paths, n), dtype=bool)
        if self._trees is None:
            self._trees = [tr.path._kdtree() for tr in self.trackers]
        with np.errstate(invalid="ignore"):
            if n_paths and n:
                # candidates per path: the points in its bounding box (without a search radius: the finite points)
                box = ((flat >= self._lo) & (flat <= self._hi)).all(axis=2)
                if not all(self._bounded):
                    box[~np.array(self._bounded)] = np.isfinite(flat).all(axis=1)
                cand_k, cand_j = np.nonzero(box)  # grouped by path, points in order
                ends = np.cumsum(np.bincount(cand_k, minlength=n_paths)).tolist()
                dist_parts, v_parts = [], []
                start = 0
                for tree, radius, end in zip(self._trees, self._radius.tolist(), ends, strict=True):
                    if end > start:
                        dist, vert = tree.query(flat[cand_j[start:end]], k=1, distance_upper_bound=radius)
                        dist_parts.append(dist)
                        v_parts.append(vert)
                    start = end
                if dist_parts:
                    # the (path, point) pairs near enough to be projected; the others are off (s = nan)
                    near = np.isfinite(np.concatenate(dist_parts))
                    pk, pj, vert = cand_k[near], cand_j[near], np.concatenate(v_parts)[near]
                    sk, dk, hk = self._project_near(pk, flat[pj], vert)
                    s[pk, pj] = sk
                    d[pk, pj] = dk
                    dh = np.abs(wrap_angle(h[pj] - hk))
                    ad = np.abs(dk)
                    tol = self._tol
                    inside = (sk >= self._s_min[pk]) & (sk <= self._s_max[pk])
                    enter[pk, pj] = inside & (ad <= tol["lateral_tol"][pk]) & (dh <= tol["heading_tol"][pk])
                    stay[pk, pj] = inside & (ad <= tol["lateral_tol_exit"][pk]) & (dh <= tol["heading_tol_exit"][pk])
        falses = [False] * n
        was = np.array([list(map(tr.on.get, ids, falses)) for tr in self.trackers], dtype=bool).reshape(n_paths, n)
        on = enter | (was & stay)
        for tr, on_k in zip(self.trackers, on.tolist(), strict=True):
            tr.on.update(zip(ids, on_k, strict=True))
        return {key: (on[k], s[k], d[k]) for k, key in enumerate(self.keys)}

    def _project_near(self, pk: np.ndarray, p: np.ndarray, vert: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`ReferencePath._project_near` of points ``p`` on paths ``pk`` (local vertex ``vert``), all at once."""
        nseg = self._nseg[pk]
        local = np.stack([np.maximum(vert - 1, 0), np.minimum(vert, nseg - 1)])
        gseg = local + self._seg_off[pk]
        gvert = local + self._vert_off[pk]
        pick, t, d = feet_on_adjacent_segments(p, self._xy[gvert], self._seg_dir[gseg], self._seg_len[gseg],
                                               local == 0, local == nseg - 1)
        gseg, gvert = gseg[pick], gvert[pick]
        s = self._arclength[gvert] + t - self._s_origin[pk]
        return s, d, self._seg_heading[gseg]


@dataclass(frozen=True)
class SharedPath:
    """One tracker for every zone path with the same polyline and tolerances.

    ``key`` is the path key of the first of them (``"<zone id>/<role>"``), ``path`` that path;
    ``members`` maps every such path key to its offset: s on it = s on ``path`` - offset.
    """

    key: str
    path: ReferencePath
    params: AssignmentParams
    members: dict[str, float]


def shared_paths(zones: Sequence[ConflictZone], assignment: AssignmentParams | None = None) -> list[SharedPath]:
    """The zones' paths grouped by polyline and tolerances, in zone order (a junction's zones share routes)."""
    groups: dict[tuple, SharedPath] = {}
    for z in zones:
        for role in ROLES:
            path = z.path(role)
            params = assignment_for(role, assignment)
            geo = (path.xy.shape, path.xy.tobytes(), path.half_width, params)
            key = path_key(z.id, role)
            group = groups.get(geo)
            if group is None:
                groups[geo] = SharedPath(key, path, params, {key: 0.0})
            else:
                group.members[key] = path.s_origin - group.path.s_origin
    return list(groups.values())


def zone_paths(zones: Sequence[ConflictZone], shared: Sequence[SharedPath] | None = None) -> list[ZonePaths]:
    """The predictor's view of each zone (its trackers: ``shared``, default :func:`shared_paths` of the zones; its
    circulating path's exits, for the route cues)."""
    shared = shared_paths(zones) if shared is None else shared
    tracker = {k: (g.key, off) for g in shared for k, off in g.members.items()}
    out = []
    for z in zones:
        mk, mo = tracker[path_key(z.id, "merging")]
        ck, co = tracker[path_key(z.id, "circulating")]
        out.append(ZonePaths(
            zone_id=z.id,
            merging_key=mk,
            circulating_key=ck,
            stop_line_s=float("nan") if z.yield_line_s is None else float(z.yield_line_s),
            merging_offset=mo,
            circulating_offset=co,
            exits=tuple(z.circulating_exits),
        ))
    return out


def assignment_for(role: str, assignment: AssignmentParams | None = None) -> AssignmentParams:
    """The path-assignment tolerances of a role: ``assignment`` if given, else those the training data uses.

    The interaction cases (:class:`cpt_predictor.data.cases.CaseParams`) judge circulating paths
    with a wider lateral tolerance (ring lanes are wide and drivers keep off the centerline); the
    predictor must see the same pairs as the data it was trained on.
    """
    return assignment if assignment is not None else CaseParams().assignment(role)


def predictor_for_zones(
    zones: Sequence[ConflictZone],
    config: PredictorConfig | None = None,
    assignment: AssignmentParams | None = None,
) -> Predictor:
    """A predictor over the zones, with a batch tracker per distinct path (:func:`shared_paths`)."""
    if not zones:
        raise ValueError("the scene has no conflict zones: nothing to predict")
    shared = shared_paths(zones, assignment)
    trackers = {g.key: BatchPathTracker(g.path, g.params) for g in shared}
    PathGroup.join(trackers)
    return Predictor(zone_paths(zones, shared), trackers, config)


def _near_enough(path: ReferencePath, params: AssignmentParams) -> AssignmentParams:
    """``params`` with the search radius cut to what can be on ``path``: the same assignments, fewer points projected.

    A sample is on a path only within the exit tolerances: at most ``lateral_tol_exit`` from it and with its
    foot at most ``end_margin`` past an end, so its nearest vertex is within the hypotenuse of that and of
    the longer of ``end_margin`` and the longest segment.  The nearest vertex of such a sample is the same
    under either radius; farther samples are off either way (NaN, or outside the tolerances).
    """
    from dataclasses import replace

    p = path_params(path, params)
    reach = math.hypot(p.lateral_tol_exit, max(p.end_margin, float(path._seg_len.max()))) * (1.0 + 1e-9) + 1e-9
    return replace(p, search_radius=reach) if reach < p.search_radius else params


def track_assignments(
    zones: Sequence[ConflictZone], tracks: TrackTable, assignment: AssignmentParams | None = None
) -> list[dict[str, tuple[float, float]]]:
    """Per row of ``tracks``: {tracker key: (s, d)} of the paths the object is on at that sample.

    The same Schmitt trigger as :func:`~cpt_predictor.scene.assignment.assign_along_track` run
    on each track's samples in time order (so identical to feeding the rows frame by frame to
    :class:`BatchPathTracker` when every track is fed from its first row), vectorized over all
    rows of all tracks at once: one projection per path, and a segmented trigger.
    """
    n = len(tracks)
    out: list[dict[str, tuple[float, float]]] = [{} for _ in range(n)]
    if n == 0:
        return out
    order = np.lexsort((tracks.timestamp_ms, tracks.track_id))
    xy = np.column_stack([tracks.x[order], tracks.y[order]])
    psi = tracks.psi_rad[order]
    k = np.arange(n)
    seg_start = np.maximum.accumulate(np.where(np.r_[True, np.diff(tracks.track_id[order]) != 0], k, 0))
    for g in shared_paths(zones, assignment):
        enter, stay, s, d = assignment_conditions(g.path, xy, psi, _near_enough(g.path, g.params))
        stay = stay | enter
        last_enter = np.maximum.accumulate(np.where(enter, k, -1))
        last_drop = np.maximum.accumulate(np.where(~stay, k, -1))
        on = (last_enter >= seg_start) & (last_enter > last_drop)
        for row, s_row, d_row in zip(order[on].tolist(), s[on].tolist(), d[on].tolist(), strict=True):
            out[row][g.key] = (s_row, d_row)
    return out
