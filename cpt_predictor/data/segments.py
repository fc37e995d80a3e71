"""Decision-free trajectory segments for learning the utility (paper Assumption 1, section III-C).

The utility is learned by inverse optimal control from trajectories "of the target vehicle" that
are free of decisions, so that the demonstrations show the driver's preferences (speed, comfort)
and not a pass/yield choice.  Here a vehicle's drive along one of a zone's paths is decision-free
when it is *not* an interaction in the sense of :mod:`cpt_predictor.data.cases`:

* it is an approach to the conflict point (CP) on the path (so it is the driving the utility
  models: approaching and going through the CP);
* no vehicle on the *conflicting* path (the circulating path for a merging vehicle and vice
  versa) reaches the CP within ``margin_s`` (default :data:`MAX_ARRIVAL_GAP_S`, the case
  threshold) of this vehicle's arrival -- nobody to pass or to yield to;
* no vehicle drives ahead of it on the same path within ``leader_dist_m`` (car following is an
  interaction too).

A segment is a stretch of ``horizon + HISTORY`` consecutive samples (default 30 + 3 at 10 Hz; the
3 history samples feed the backward differences of speed, acceleration and jerk at the first
future step, see :mod:`cpt_predictor.utility.features`) of such a drive: on the path (from the
start of the approach, through the CP, until the vehicle leaves the path or its covered s range),
without gaps in the sampling.  ``role`` is ``"merging"`` or ``"circulating"``: the paper learns the
target's utility, i.e. from ``role == "merging"`` segments; circulating ones are returned as well
(filter as needed).  Segments of one drive do not overlap unless ``stride`` is smaller than their
length.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cpt_predictor.data.cases import (
    MAX_ARRIVAL_GAP_S,
    CaseParams,
    PathTrack,
    approaches,
    bridge_off_path,
    zone_path_tracks,
)
from cpt_predictor.data.frames import DT_MS
from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.scene.conflicts import ROLES

#: Future samples of a segment (N); 3 s at 10 Hz.
HORIZON = 30
#: History samples before the horizon (backward differences up to jerk need 3).
HISTORY = 3
#: No vehicle ahead on the same path within this distance (m).
LEADER_DIST_M = 30.0
#: No vehicle on the conflicting path reaches the CP within this time (s) of the vehicle's arrival.
MARGIN_S = MAX_ARRIVAL_GAP_S


@dataclass(eq=False)
class Segment:
    """One decision-free s-trajectory: ``t_ms, s, v`` have ``horizon + HISTORY`` samples (10 Hz).

    ``s`` is the Frenet coordinate on the ``role`` path of zone ``zone_id`` (negative before the
    CP); ``v`` the speed hypot(vx, vy).  The first :data:`HISTORY` samples are the history.
    """

    file: str
    track_id: int
    zone_id: str
    role: str
    t_ms: np.ndarray
    s: np.ndarray
    v: np.ndarray

    def s_from_speed(self) -> np.ndarray:
        """Positions ``s[0] + cumulative trapezoid of v``: a smooth alternative to the projected ``s``.

        The projected positions carry centimetre-level noise that the third backward difference
        (jerk, divided by dt^3) amplifies: on DR_USA_Roundabout_FT merging segments the 95th
        percentile of |jerk| is ~50 m/s^3 from ``s`` and ~2 m/s^3 from this (the recorded
        velocities are smoothed by the dataset's tracker).  Speed is taken along the path
        (hypot(vx, vy); its along-path share differs by well under 1 % for on-path vehicles).
        """
        dt = np.diff(self.t_ms) / 1000.0
        steps = 0.5 * (self.v[1:] + self.v[:-1]) * dt
        return self.s[0] + np.concatenate(([0.0], np.cumsum(steps)))


def _leader_gap(pts: Sequence[PathTrack]) -> list[np.ndarray]:
    """Per vehicle and sample: distance (m) to the nearest on-path vehicle ahead at that time (inf if none)."""
    if not pts:
        return []
    t = np.concatenate([p.t_ms for p in pts])
    s = np.concatenate([p.s for p in pts])
    on = np.concatenate([p.on for p in pts])
    sel = np.flatnonzero(on)
    order = sel[np.lexsort((s[sel], t[sel]))]
    gap = np.full(t.shape[0], np.inf)
    same_t = t[order[1:]] == t[order[:-1]]
    g = s[order[1:]] - s[order[:-1]]
    gap[order[:-1][same_t]] = g[same_t]
    return np.split(gap, np.cumsum([p.t_ms.shape[0] for p in pts])[:-1])


def free_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges of the runs of True in ``mask``."""
    m = np.concatenate(([False], np.asarray(mask, bool), [False]))
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def segments_from_path_tracks(
    own: Sequence[PathTrack],
    conflicting: Sequence[PathTrack],
    file_name: str,
    zone_id: str,
    role: str,
    s_range: tuple[float, float] = (-np.inf, np.inf),
    horizon: int = HORIZON,
    stride: int | None = None,
    margin_s: float = MARGIN_S,
    leader_dist_m: float = LEADER_DIST_M,
    params: CaseParams | None = None,
) -> list[Segment]:
    """Decision-free segments of the vehicles ``own`` on one path (module docstring).

    ``conflicting`` are all vehicles' states on the zone's other path; ``s_range`` the covered s
    range of the own path; ``stride`` (default: the segment length) the step between segment
    starts; ``params`` the case thresholds that define approaches (distances as for the role).
    """
    params = params or CaseParams()
    length = horizon + HISTORY
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    stride = length if stride is None else int(stride)
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    own_dist, other_dist = (
        (params.max_target_dist_m, params.max_interacting_dist_m)
        if role == "merging"
        else (params.max_interacting_dist_m, params.max_target_dist_m)
    )
    other_arrivals = {}
    for p in conflicting:
        for a in approaches(p, other_dist, params, None, "other"):
            other_arrivals.setdefault(p.track_id, []).append(a.t_arrive_ms)
    gaps = _leader_gap(own)
    margin_ms = margin_s * 1000.0
    out: list[Segment] = []
    for p, gap in zip(own, gaps, strict=True):
        if p.t_ms.shape[0] < length:
            continue
        on = bridge_off_path(p.on, p.t_ms, p.s, params.max_off_path_ms)
        steps_ok = np.concatenate((np.diff(p.t_ms) == DT_MS, [False]))
        for a in approaches(p, own_dist, params, None, role):
            rivals = [
                t for tid, ts in other_arrivals.items() if tid != p.track_id for t in ts
                if abs(t - a.t_arrive_ms) <= margin_ms
            ]
            if rivals:
                continue
            # the drive: the approach run, continued past the CP while on the path and regularly sampled
            end = a.stop
            while end < p.t_ms.shape[0] and on[end] and steps_ok[end - 1]:
                end += 1
            idx = np.arange(a.start, end)
            ok = (p.s[idx] >= s_range[0]) & (p.s[idx] <= s_range[1]) & (gap[idx] > leader_dist_m)
            for lo, hi in free_runs(ok):
                lo, hi = a.start + lo, a.start + hi
                # split where the sampling is not regular
                cuts = [lo, *(int(j) + 1 for j in np.flatnonzero(~steps_ok[lo : hi - 1]) + lo), hi]
                for c0, c1 in zip(cuts[:-1], cuts[1:], strict=True):
                    for st in range(c0, c1 - length + 1, stride):
                        sl = slice(st, st + length)
                        seg = Segment(file_name, int(p.track_id), str(zone_id), role, p.t_ms[sl].copy(),
                                      p.s[sl].copy(), p.v[sl].copy())
                        out.append(seg)
    return out


def decision_free_segments(
    scene: Any,
    tracks: TrackTable,
    file_name: str,
    horizon: int = HORIZON,
    stride: int | None = None,
    margin_s: float = MARGIN_S,
    leader_dist_m: float = LEADER_DIST_M,
    roles: Sequence[str] = ROLES,
    params: CaseParams | None = None,
    path_tracks_by_zone: dict | None = None,
) -> list[Segment]:
    """Decision-free segments of every zone of ``scene`` in one track file (module docstring).

    ``params`` are the case thresholds (approach definition, path assignment).
    ``path_tracks_by_zone`` (``zone id -> (merging, circulating)`` path tracks, as from
    :func:`~cpt_predictor.data.cases.zone_path_tracks`) avoids recomputing the path assignment when
    cases are extracted from the same file.
    """
    params = params or CaseParams()
    bad = [r for r in roles if r not in ROLES]
    if bad:
        raise ValueError(f"roles must be 'merging' and/or 'circulating', got {bad}")
    out: list[Segment] = []
    for zone in scene.zones:
        zid = str(zone.id)
        if path_tracks_by_zone is not None and zid in path_tracks_by_zone:
            m, c = path_tracks_by_zone[zid]
        else:
            m, c = zone_path_tracks(zone, tracks, params)
        for role in roles:
            own, other = (m, c) if role == "merging" else (c, m)
            path = zone.merging if role == "merging" else zone.circulating
            out.extend(
                segments_from_path_tracks(
                    own, other, file_name, zid, role, s_range=(path.s_start, path.s_end), horizon=horizon,
                    stride=stride, margin_s=margin_s, leader_dist_m=leader_dist_m, params=params,
                )
            )
    return out


def stack_segments(segments: Sequence[Segment], field: str = "s") -> np.ndarray:
    """One field (``"s"``, ``"v"``, ``"t_ms"`` or ``"s_from_speed"``) of equally long segments as (M, L)."""
    if field not in ("s", "v", "t_ms", "s_from_speed"):
        raise ValueError(f"field must be 's', 'v', 't_ms' or 's_from_speed', got {field!r}")
    if not segments:
        return np.empty((0, 0), dtype=np.int64 if field == "t_ms" else np.float64)
    rows = [sg.s_from_speed() if field == "s_from_speed" else getattr(sg, field) for sg in segments]
    lengths = {r.shape[0] for r in rows}
    if len(lengths) > 1:
        raise ValueError(f"segments differ in length: {sorted(lengths)}")
    return np.stack(rows)
