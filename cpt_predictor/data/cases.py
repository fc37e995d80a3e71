"""Interaction cases: a target on a zone's merging path and a vehicle on its circulating path.

For each conflict zone of a scene (see :mod:`cpt_predictor.scene`) every track is assigned,
sample by sample, to the zone's two reference paths using position and heading
(:func:`cpt_predictor.scene.assignment.assign_along_track`; :mod:`cpt_predictor.data.path_tracks`),
giving its Frenet ``(s, d)`` with ``s`` signed relative to the conflict point (CP; negative before
it).  The circulating path uses a wider lateral tolerance (:data:`CIRCULATING_LATERAL_TOL_M`, see
``CaseParams.assignment``): the ring lanelets of the INTERACTION roundabouts are far wider than a lane.

An *approach* of a vehicle to the CP along a path is a run of consecutive on-path samples with
``s < 0`` that ends where the vehicle crosses ``s = 0`` while still on the path.  Its arrival
time is interpolated linearly between the two samples around the crossing.  The run must
start at least :data:`MIN_APPROACH_M` before the CP (this drops vehicles that join the path
only at the CP -- e.g. merging vehicles seen on the circulating path -- and vehicles first
recorded next to the CP); it is broken by gaps in the track longer than ``max_gap_ms``.  Short
off-path spells (<= :data:`MAX_OFF_PATH_MS`, where the assignment flickers) are bridged.

A case pairs a target approach T on the merging path with an interacting approach I on the
circulating path of the same zone (different vehicles) such that

* the two arrival times differ by at most :data:`MAX_ARRIVAL_GAP_S`;
* at some common time both are approaching: T within :data:`MAX_TARGET_DIST_M` and I within
  :data:`MAX_INTERACTING_DIST_M` before the CP;
* from that time on there are at least :data:`MIN_SAMPLES_BEFORE` samples (one frame) before
  the first of the two arrives.

The label is *pass* if T reaches the CP first, else *yield*.

Which interacting vehicles (``CaseParams.pairing``):

* ``"each_side"`` (default): of the circulating vehicles arriving within the arrival gap, the
  last one arriving before T (T yielded to it: a yield case) and the first one arriving after T
  (T went ahead of it: a pass case).  These are the two decisions T made at the CP; vehicles
  further away in time were decided on earlier, with a closer vehicle in between.  Adjacency is
  judged among all circulating approaches, before the other conditions; if the adjacent vehicle
  fails them there is no case on that side.
* ``"nearest"``: only the one vehicle with the smallest arrival gap (one case per target).
* ``"all"``: every circulating vehicle that meets the conditions.

The case's samples run on a regular 100 ms grid from the first common approaching time to the
later of the two arrivals (the first sample at or past it; fewer if a track ends earlier).
``s, d`` are the Frenet coordinates on the vehicle's own path (T: merging, I: circulating);
``v`` is the speed ``hypot(vx, vy)`` (non-negative, as eq. ``TTC_cal`` uses it).  Short gaps
(<= ``max_gap_ms``) in a track are bridged by linear interpolation of s, d and v.  The samples
also end where a vehicle that has arrived leaves the range in which the path assignment projects
it (s = nan) or projects before the CP again (s < 0: past the path's end).

A pair seen at several zones that share a merging path is kept once (:func:`drop_duplicate_pairs`).
Dropped candidates are counted by reason in an optional ``collections.Counter``; see
:data:`DROP_REASONS`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cpt_predictor.data.path_tracks import PathTrack, path_tracks
from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.pair.window import DT_MS, WINDOW
from cpt_predictor.scene.conflicts import DEFAULT_BEFORE_CIRCULATING, DEFAULT_BEFORE_MERGING

#: T must be within this distance (m) before the CP while I approaches, and I within this one while T
#: approaches: the online pair ranges (the paper gives no value), the lengths the scene's reference paths
#: cover before the conflict point (as :class:`~cpt_predictor.online.predictor.PredictorConfig`).
MAX_TARGET_DIST_M = DEFAULT_BEFORE_MERGING
MAX_INTERACTING_DIST_M = DEFAULT_BEFORE_CIRCULATING
#: The two arrival times at the CP differ by at most this (s): above the 4-5 s critical gaps usually
#: reported for roundabout entries, so that accepted and rejected gaps near the critical one are kept.
MAX_ARRIVAL_GAP_S = 6.0
#: An approach must be observed on its path from at least this far (m) before the CP.
MIN_APPROACH_M = 10.0
#: Samples required before the first arrival from the first common approaching time.
MIN_SAMPLES_BEFORE = WINDOW
#: Lateral tolerance (m) to join a circulating path.  The ring lanelets of the INTERACTION roundabouts
#: are 8-15 m wide and drivers keep to the inside of the ring, 2-5 m from the lanelet centerline.
CIRCULATING_LATERAL_TOL_M = 4.0
#: Off-path spells up to this long (ms) inside an approach are bridged (:func:`bridge_off_path`).
MAX_OFF_PATH_MS = 500
#: Longest gap (ms) between consecutive samples of a track bridged by interpolation.
MAX_GAP_MS = 300

PAIRINGS = ("each_side", "nearest", "all")

#: Reasons counted in ``extract_cases(..., counts=Counter())``.
DROP_REASONS = {
    "target_leaves_before_cp": "on the merging path near the CP, leaves it (or the track ends) before the CP",
    "interacting_leaves_before_cp": "on the circulating path near the CP, leaves it (exit, track end) before the CP",
    "target_approach_too_short": "reaches the CP on the merging path but is on it for < MIN_APPROACH_M before",
    "interacting_approach_too_short": "reaches the CP on the circulating path, on it < MIN_APPROACH_M before",
    "target_without_interacting": "a target approach with no circulating vehicle within MAX_ARRIVAL_GAP_S",
    "pair_not_simultaneous": "never both within their distance thresholds at the same time before the CP",
    "pair_too_short": "fewer than MIN_SAMPLES_BEFORE common samples before the first arrival",
    "pair_not_selected": "meets the conditions but is not selected by the pairing rule",
    "pair_duplicate": "the same pair at another zone sharing the merging path, kept there (drop_duplicate_pairs)",
}


@dataclass(frozen=True)
class CaseParams:
    """Thresholds of case extraction (defaults: the module constants)."""

    max_target_dist_m: float = MAX_TARGET_DIST_M
    max_interacting_dist_m: float = MAX_INTERACTING_DIST_M
    max_arrival_gap_s: float = MAX_ARRIVAL_GAP_S
    min_approach_m: float = MIN_APPROACH_M
    min_samples_before: int = MIN_SAMPLES_BEFORE
    max_gap_ms: int = MAX_GAP_MS
    max_off_path_ms: float = MAX_OFF_PATH_MS
    pairing: str = "each_side"
    #: path assignment on the merging path (:class:`cpt_predictor.scene.assignment.AssignmentParams`;
    #: None: its defaults)
    merging_assignment: Any = None
    #: ... on the circulating path (None: its defaults with ``lateral_tol=CIRCULATING_LATERAL_TOL_M``)
    circulating_assignment: Any = None

    def assignment(self, role: str) -> Any:
        """The AssignmentParams used for the ``"merging"`` or ``"circulating"`` path."""
        from cpt_predictor.scene.assignment import AssignmentParams

        if role == "merging":
            return self.merging_assignment if self.merging_assignment is not None else AssignmentParams()
        if role == "circulating":
            if self.circulating_assignment is not None:
                return self.circulating_assignment
            return AssignmentParams(lateral_tol=CIRCULATING_LATERAL_TOL_M)
        raise ValueError(f"role must be 'merging' or 'circulating', got {role!r}")

    def __post_init__(self) -> None:
        if self.pairing not in PAIRINGS:
            raise ValueError(f"pairing must be one of {PAIRINGS}, got {self.pairing!r}")
        for name in ("max_target_dist_m", "max_interacting_dist_m", "max_arrival_gap_s", "min_approach_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"CaseParams.{name} must be > 0, got {getattr(self, name)}")
        if self.min_samples_before < 1 or self.max_gap_ms < DT_MS:
            raise ValueError(
                f"CaseParams: min_samples_before must be >= 1 and max_gap_ms >= {DT_MS}, "
                f"got {self.min_samples_before}, {self.max_gap_ms}"
            )


@dataclass(eq=False)
class InteractionCase:
    """One target/interacting pair at one conflict zone (arrays over ``t_ms``, 10 Hz).

    ``s_*`` (m, negative before the CP) and ``d_*`` (m, left positive) on the vehicle's own path,
    ``v_*`` speed hypot(vx, vy) (m/s).  ``t_arrive_*_ms`` are interpolated arrival times at the
    CP (float ms).  ``stop_line_s`` is where the model holds a yielding target, the zone's
    :attr:`~cpt_predictor.scene.conflicts.ConflictZone.yield_line_s` (its stop line at a roundabout; nan if
    none, and at a junction).
    """

    file: str
    zone_id: str
    target_id: int
    interacting_id: int
    label_pass: bool
    t_ms: np.ndarray
    s_T: np.ndarray
    d_T: np.ndarray
    v_T: np.ndarray
    s_I: np.ndarray
    d_I: np.ndarray
    v_I: np.ndarray
    t_arrive_T_ms: float
    t_arrive_I_ms: float
    stop_line_s: float

    @property
    def n_before(self) -> int:
        """Samples strictly before the first arrival at the CP."""
        return int(np.searchsorted(self.t_ms, min(self.t_arrive_T_ms, self.t_arrive_I_ms), side="left"))


@dataclass(eq=False)
class Approach:
    """A run of on-path samples ``[start, stop)`` of ``track`` that ends by reaching the CP."""

    track: PathTrack
    start: int
    stop: int  # index of the first sample at or past the CP (the crossing sample)
    t_arrive_ms: float

    def time_within(self, dist_m: float) -> float:
        """First time (ms, a sample time) in the run with s >= -dist_m."""
        s = self.track.s[self.start : self.stop]
        k = int(np.argmax(s >= -dist_m))
        if s[k] < -dist_m:
            return math.inf
        return float(self.track.t_ms[self.start + k])


def bridge_off_path(on: np.ndarray, t_ms: np.ndarray, s: np.ndarray, max_off_ms: float) -> np.ndarray:
    """``on`` with short off-path spells filled in.

    A spell of off-path samples lasting at most ``max_off_ms`` between two on-path samples is set on
    if ``s`` is finite through it and does not go back by more than 1 m (the assignment flickering
    where a wide lane makes the vehicle drift past the lateral tolerance).
    """
    on = np.asarray(on, dtype=bool)
    idx = np.flatnonzero(on)
    if idx.size < 2 or max_off_ms <= 0:
        return on
    holes = np.flatnonzero(np.diff(idx) > 1)
    if holes.size == 0:
        return on
    out = on.copy()
    for h in holes:
        i, j = int(idx[h]), int(idx[h + 1])
        if t_ms[j] - t_ms[i] - DT_MS > max_off_ms:
            continue
        seg = s[i : j + 1]
        if np.all(np.isfinite(seg)) and np.min(seg[1:]) >= seg[0] - 1.0:
            out[i + 1 : j] = True
    return out


def approaches(
    pt: PathTrack, max_dist_m: float, params: CaseParams, counts: Counter | None, role: str
) -> list[Approach]:
    """All approaches of ``pt`` to the CP (see the module docstring); drops are counted."""
    t, s = pt.t_ms, pt.s
    n = t.shape[0]
    if n < 2:
        return []
    on = bridge_off_path(pt.on, t, s, params.max_off_path_ms)
    ok_step = np.diff(t) <= params.max_gap_ms
    # crossing at k: on[k-1], on[k], s[k-1] < 0 <= s[k], gap small
    cross = np.flatnonzero(on[:-1] & on[1:] & (s[:-1] < 0) & (s[1:] >= 0) & ok_step) + 1
    # run breaks: a sample that is off-path, past the CP, or after a long gap
    inside = on & (s < 0)
    out: list[Approach] = []
    crossed = np.zeros(n, dtype=bool)  # samples of runs that end at the CP
    prev_stop = 0
    for k in cross:
        j = k - 1
        while j - 1 >= prev_stop and inside[j - 1] and ok_step[j - 1]:
            j -= 1
        crossed[j:k] = True
        if s[j] > -params.min_approach_m:
            _count(counts, f"{role}_approach_too_short")
        else:
            s0, s1 = s[k - 1], s[k]
            out.append(Approach(pt, j, int(k), float(t[k - 1] + (t[k] - t[k - 1]) * (-s0 / (s1 - s0)))))
        prev_stop = int(k)
    # runs of approaching samples within max_dist_m that do not end at the CP
    lost = inside & (s >= -max_dist_m) & ~crossed
    if lost.any():
        breaks = ~(lost[1:] & lost[:-1] & ok_step)
        runs = int(lost[0]) + int(np.count_nonzero(lost[1:] & breaks))
        _count(counts, f"{role}_leaves_before_cp", runs)
    return out


def _count(counts: Counter | None, reason: str, n: int = 1) -> None:
    if counts is not None:
        counts[reason] += n


def _resample(pt: PathTrack, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.interp(grid, pt.t_ms, pt.s), np.interp(grid, pt.t_ms, pt.d), np.interp(grid, pt.t_ms, pt.v))


def _covered_until(pt: PathTrack, t_from: float, t_to: float, max_gap_ms: int) -> float:
    """Last time <= t_to up to which pt has samples from t_from without a gap > max_gap_ms."""
    t = pt.t_ms
    lo = int(np.searchsorted(t, t_from, side="right")) - 1
    hi = int(np.searchsorted(t, t_to, side="left"))
    hi = min(hi, t.shape[0] - 1)
    if lo < 0:
        return -math.inf
    seg = t[lo : hi + 1]
    big = np.flatnonzero(np.diff(seg) > max_gap_ms)
    if big.size:
        return float(seg[big[0]])
    return float(min(seg[-1], t_to))


def make_case(
    target: Approach,
    inter: Approach,
    zone_id: str,
    file_name: str,
    stop_line_s: float,
    params: CaseParams,
    counts: Counter | None = None,
) -> InteractionCase | None:
    """The case of one (target, interacting) approach pair, or None (drop counted)."""
    t0f = max(target.time_within(params.max_target_dist_m), inter.time_within(params.max_interacting_dist_m))
    t_first = min(target.t_arrive_ms, inter.t_arrive_ms)
    t_last = max(target.t_arrive_ms, inter.t_arrive_ms)
    if not t0f < t_first:
        _count(counts, "pair_not_simultaneous")
        return None
    t0 = int(t0f)
    # grid to the first sample at or past the later arrival, while both tracks have data
    t_end = math.ceil((t_last - t0) / DT_MS) * DT_MS + t0
    t_end = min(
        t_end,
        _covered_until(target.track, t0, t_end, params.max_gap_ms),
        _covered_until(inter.track, t0, t_end, params.max_gap_ms),
    )
    grid = t0 + DT_MS * np.arange(int(math.floor((t_end - t0) / DT_MS)) + 1, dtype=np.int64)
    if int(np.searchsorted(grid, t_first, side="left")) < params.min_samples_before:
        _count(counts, "pair_too_short")
        return None
    s_T, d_T, v_T = _resample(target.track, grid)
    s_I, d_I, v_I = _resample(inter.track, grid)
    # after its arrival a vehicle may leave the path's projection range (s = nan) or, past the path's end,
    # project back onto its start (s < 0 again): the samples end there
    with np.errstate(invalid="ignore"):
        left = ((grid > target.t_arrive_ms) & ~(s_T >= 0)) | ((grid > inter.t_arrive_ms) & ~(s_I >= 0))
    bad = np.flatnonzero(left | ~np.isfinite(s_T) | ~np.isfinite(s_I) | ~np.isfinite(d_T) | ~np.isfinite(d_I))
    if bad.size:
        k = int(bad[0])
        grid, s_T, d_T, v_T, s_I, d_I, v_I = (a[:k] for a in (grid, s_T, d_T, v_T, s_I, d_I, v_I))
    return InteractionCase(
        file=file_name,
        zone_id=str(zone_id),
        target_id=int(target.track.track_id),
        interacting_id=int(inter.track.track_id),
        label_pass=bool(target.t_arrive_ms < inter.t_arrive_ms),
        t_ms=grid,
        s_T=s_T,
        d_T=d_T,
        v_T=v_T,
        s_I=s_I,
        d_I=d_I,
        v_I=v_I,
        t_arrive_T_ms=target.t_arrive_ms,
        t_arrive_I_ms=inter.t_arrive_ms,
        stop_line_s=float("nan") if stop_line_s is None else float(stop_line_s),
    )


def cases_from_path_tracks(
    merging: Sequence[PathTrack],
    circulating: Sequence[PathTrack],
    zone_id: str,
    file_name: str,
    stop_line_s: float | None = None,
    params: CaseParams | None = None,
    counts: Counter | None = None,
) -> list[InteractionCase]:
    """Cases of one zone from the vehicles' states on its merging and circulating paths.

    ``merging`` / ``circulating``: one :class:`PathTrack` per vehicle against each path.  The
    selection rules are in the module docstring.  Cases are ordered by target arrival time,
    yield case before pass case.
    """
    params = params or CaseParams()
    sl = float("nan") if stop_line_s is None else float(stop_line_s)
    targets = [a for pt in merging for a in approaches(pt, params.max_target_dist_m, params, counts, "target")]
    inters = [
        a for pt in circulating for a in approaches(pt, params.max_interacting_dist_m, params, counts, "interacting")
    ]
    inters.sort(key=lambda a: a.t_arrive_ms)
    arr_i = np.array([a.t_arrive_ms for a in inters], dtype=float)
    gap_ms = params.max_arrival_gap_s * 1000.0
    out: list[InteractionCase] = []
    for tg in sorted(targets, key=lambda a: a.t_arrive_ms):
        tid = tg.track.track_id
        near = [i for i in np.flatnonzero(np.abs(arr_i - tg.t_arrive_ms) <= gap_ms) if inters[i].track.track_id != tid]
        if not near:
            _count(counts, "target_without_interacting")
            continue
        if params.pairing == "each_side":
            before = [i for i in near if arr_i[i] <= tg.t_arrive_ms]
            after = [i for i in near if arr_i[i] > tg.t_arrive_ms]
            chosen = ([before[-1]] if before else []) + ([after[0]] if after else [])
            _count(counts, "pair_not_selected", len(near) - len(chosen))
            for i in chosen:
                c = make_case(tg, inters[i], zone_id, file_name, sl, params, counts)
                if c is not None:
                    out.append(c)
            continue
        made = [
            (abs(arr_i[i] - tg.t_arrive_ms), make_case(tg, inters[i], zone_id, file_name, sl, params, counts))
            for i in near
        ]
        made = [(g, c) for g, c in made if c is not None]
        if params.pairing == "nearest" and made:
            made.sort(key=lambda gc: gc[0])
            _count(counts, "pair_not_selected", len(made) - 1)
            made = made[:1]
        out.extend(sorted((c for _, c in made), key=lambda c: c.t_arrive_I_ms))
    return out


def zone_path_tracks(
    zone: Any, tracks: TrackTable, params: CaseParams | None = None
) -> tuple[list[PathTrack], list[PathTrack]]:
    """Every track's states on the zone's merging and on its circulating path."""
    params = params or CaseParams()
    return (
        path_tracks(zone.merging, tracks, params.assignment("merging")),
        path_tracks(zone.circulating, tracks, params.assignment("circulating")),
    )


def zones_path_tracks(
    zones: Sequence[Any], tracks: TrackTable, params: CaseParams | None = None
) -> dict[str, tuple[list[PathTrack], list[PathTrack]]]:
    """:func:`zone_path_tracks` of every zone, by zone id.

    Paths with the same polyline, lane width and tolerances (a junction's zones share their routes'
    polylines, :mod:`cpt_predictor.scene.junction_zones`) are assigned once; the others get the
    same tracks with s shifted to their own conflict point.
    """
    params = params or CaseParams()
    done: dict[tuple, tuple[float, list[PathTrack]]] = {}
    out: dict[str, tuple[list[PathTrack], list[PathTrack]]] = {}
    for zone in zones:
        pair = []
        for role in ("merging", "circulating"):
            path = zone.merging if role == "merging" else zone.circulating
            assignment = params.assignment(role)
            key = (path.xy.shape, path.xy.tobytes(), path.half_width, assignment)
            if key not in done:
                done[key] = (path.s_origin, path_tracks(path, tracks, assignment))
            origin, pts = done[key]
            offset = path.s_origin - origin
            pair.append(pts if offset == 0 else [replace(pt, s=pt.s - offset) for pt in pts])
        out[str(zone.id)] = (pair[0], pair[1])
    return out


def extract_cases(
    scene: Any,
    tracks: TrackTable,
    file_name: str,
    params: CaseParams | None = None,
    counts: Counter | None = None,
    path_tracks_by_zone: dict[str, tuple[list[PathTrack], list[PathTrack]]] | None = None,
) -> list[InteractionCase]:
    """Interaction cases of every conflict zone of ``scene`` in one track file.

    ``scene.zones`` are :class:`cpt_predictor.scene.ConflictZone` (``id``, ``merging``,
    ``circulating``, ``yield_line_s``).  ``file_name`` labels the cases (e.g. the CSV's name).
    Drops are added to ``counts`` by reason (:data:`DROP_REASONS`).  ``path_tracks_by_zone``
    (zone id -> :func:`zone_path_tracks`) reuses path assignments computed before.
    """
    params = params or CaseParams()
    out: list[InteractionCase] = []
    for zone in scene.zones:
        if path_tracks_by_zone is not None and str(zone.id) in path_tracks_by_zone:
            m, c = path_tracks_by_zone[str(zone.id)]
        else:
            m, c = zone_path_tracks(zone, tracks, params)
        out.extend(cases_from_path_tracks(m, c, str(zone.id), file_name, zone.yield_line_s, params, counts))
    return drop_duplicate_pairs(out, counts)


def _lateral_offset(case: InteractionCase) -> float:
    k = max(case.n_before, 1)
    return float(np.mean(np.abs(case.d_T[:k])) + np.mean(np.abs(case.d_I[:k])))


def drop_duplicate_pairs(cases: Sequence[InteractionCase], counts: Counter | None = None) -> list[InteractionCase]:
    """One case per (file, target, interacting) pair; order kept.

    Zones that share a merging path (one entry lane against several ring lanes, as in
    DR_CHN_Roundabout_LN) can each see the same pair; the case kept is the one in which the two
    vehicles are closest to their paths (smallest mean |d_T| + |d_I| before the first arrival),
    i.e. the zone whose lanes they actually drive.  Others are counted as ``pair_duplicate``.
    """
    best: dict[tuple, int] = {}
    for i, c in enumerate(cases):
        key = (c.file, c.target_id, c.interacting_id)
        j = best.get(key)
        if j is None or _lateral_offset(c) < _lateral_offset(cases[j]):
            best[key] = i
    keep = set(best.values())
    _count(counts, "pair_duplicate", len(cases) - len(keep))
    return [c for i, c in enumerate(cases) if i in keep]
