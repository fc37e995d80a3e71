"""Who reaches a conflict point first: the labels of any pair of vehicles, e.g. every pair the node publishes.

The interaction cases (:mod:`cpt_predictor.data.cases`) keep only pairs in which both vehicles reach the
conflict point (CP) within a few seconds of each other; the node publishes a pair whenever a target on a
zone's merging path and a vehicle on its circulating path are both within range before the CP.  This
module labels any such pair at any time from the recordings:

* :func:`path_runs` follows one vehicle on one path: per sample, the run of on-path samples before the CP
  it belongs to, and how that run ends: it **reaches** the CP (the crossing time interpolated as in
  :func:`cpt_predictor.data.cases.approaches`), the vehicle **leaves** the path before the CP while its
  track goes on (an exit, a turn), or the track **ends** (the recording, a gap longer than ``max_gap_ms``);
* :func:`pair_passages` labels pair-frames ``(zone, target, interacting, t)``: one car reaches the CP
  first while the other has not (yet).  The target passes if it is first, which includes an interacting
  vehicle that leaves its path before the CP (:data:`INTERACTING_LEAVES`, reported separately); the
  target yields if the interacting vehicle is first.  A pair is unlabelled when neither outcome is
  observed (both tracks end, or the target leaves its path first).

The same path assignment as the cases (``CaseParams.assignment``, short off-path spells bridged), so a
pair that is a case gets the case's label.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cpt_predictor.data.cases import CaseParams, PathTrack, bridge_off_path, zone_path_tracks
from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.model.route import CUE_COLUMNS, MAX_EXITS
from cpt_predictor.pair.route_fit import RouteData, route_data
from cpt_predictor.scene.routes import PathExit, route_features

#: How a run of on-path samples before the CP ends (codes of :attr:`PathRuns.end`).
REACHES, LEAVES, ENDS = 0, 1, 2
#: Categories of a labelled pair-frame (:attr:`PairPassages.category`).
BOTH_REACH = "both_reach"
INTERACTING_LEAVES = "interacting_leaves"
INTERACTING_UNSEEN = "interacting_not_seen_arriving"
TARGET_UNSEEN = "target_not_seen_arriving"
CATEGORIES = (BOTH_REACH, INTERACTING_LEAVES, INTERACTING_UNSEEN, TARGET_UNSEEN)


@dataclass(eq=False)
class PathRuns:
    """One vehicle on one path: per sample, the end of its run before the CP (NaN / -1 off such a run).

    ``arrive_ms``: when the run reaches the CP (float ms; NaN if it does not); ``end``: :data:`REACHES`,
    :data:`LEAVES` or :data:`ENDS` (-1 for samples not on a run before the CP); ``end_ms``: the run's
    last sample before the CP (for LEAVES / ENDS: the last time the vehicle was seen on the path).
    """

    track_id: int
    t_ms: np.ndarray
    s: np.ndarray
    d: np.ndarray
    v: np.ndarray
    arrive_ms: np.ndarray
    end: np.ndarray
    end_ms: np.ndarray

    def at(self, t_ms: float) -> int:
        """Index of the sample at ``t_ms`` (-1 if there is none within half a sample period)."""
        k = int(np.searchsorted(self.t_ms, t_ms))
        for j in (k, k - 1):
            if 0 <= j < self.t_ms.size and abs(float(self.t_ms[j]) - t_ms) <= 50.0:
                return j
        return -1


def path_runs(pt: PathTrack, params: CaseParams | None = None) -> PathRuns:
    """The runs before the CP of one vehicle on one path (see the module docstring)."""
    params = params or CaseParams()
    t, s = pt.t_ms.astype(float), pt.s
    n = t.size
    on = bridge_off_path(pt.on, pt.t_ms, s, params.max_off_path_ms) if n else np.zeros(0, bool)
    with np.errstate(invalid="ignore"):
        before = on & (s < 0)
    arrive = np.full(n, np.nan)
    end = np.full(n, -1, dtype=np.int8)
    end_ms = np.full(n, np.nan)
    ok_step = np.diff(t) <= params.max_gap_ms
    k = n - 1
    while k >= 0:
        if not before[k]:
            k -= 1
            continue
        j = k  # the run's last sample before the CP is k; find its first
        while j - 1 >= 0 and before[j - 1] and ok_step[j - 1]:
            j -= 1
        nxt = k + 1
        if nxt < n and ok_step[k] and on[nxt] and s[nxt] >= 0:
            s0, s1 = s[k], s[nxt]
            arrive[j:k + 1] = t[k] + (t[nxt] - t[k]) * (-s0 / (s1 - s0))
            end[j:k + 1] = REACHES
        elif nxt < n and ok_step[k]:
            end[j:k + 1] = LEAVES
        else:
            end[j:k + 1] = ENDS
        end_ms[j:k + 1] = t[k]
        k = j - 1
    return PathRuns(pt.track_id, pt.t_ms, s, pt.d, pt.v, arrive, end, end_ms)


@dataclass(eq=False)
class PassageTable:
    """The :class:`PathRuns` of every vehicle on every path of a scene in one track file."""

    runs: dict[tuple[str, str, int], PathRuns]

    @classmethod
    def from_tracks(cls, scene, tracks: TrackTable, params: CaseParams | None = None,
                    path_tracks_by_zone: dict | None = None) -> PassageTable:
        """Every zone's merging and circulating runs (``scene.zones``; the cases' path assignment, or the
        :func:`~cpt_predictor.data.cases.zone_path_tracks` of ``path_tracks_by_zone`` computed before)."""
        params = params or CaseParams()
        runs: dict[tuple[str, str, int], PathRuns] = {}
        for zone in scene.zones:
            if path_tracks_by_zone is not None and str(zone.id) in path_tracks_by_zone:
                merging, circulating = path_tracks_by_zone[str(zone.id)]
            else:
                merging, circulating = zone_path_tracks(zone, tracks, params)
            for role, pts in (("merging", merging), ("circulating", circulating)):
                for pt in pts:
                    runs[(str(zone.id), role, int(pt.track_id))] = path_runs(pt, params)
        return cls(runs)

    def run(self, zone_id: str, role: str, track_id: object) -> PathRuns | None:
        """The runs of one vehicle on one path (None if it is never on it)."""
        try:
            return self.runs.get((str(zone_id), role, int(track_id)))  # type: ignore[call-overload]
        except (TypeError, ValueError):
            return None


@dataclass(eq=False)
class PairPassages:
    """Labels of P pair-frames (:func:`pair_passages`); every array has one entry per pair-frame.

    ``labelled``: one car reached the CP first while the other had not; ``label_pass``: the target did;
    ``first_ms``: when (NaN unlabelled); ``time_to_passage_s``: seconds from the frame until then;
    ``category``: one of :data:`CATEGORIES` ("" unlabelled); ``target_arrive_ms`` / ``interacting_arrive_ms``:
    each car's arrival in its current run (NaN if that run does not reach the CP).
    """

    labelled: np.ndarray
    label_pass: np.ndarray
    first_ms: np.ndarray
    time_to_passage_s: np.ndarray
    category: np.ndarray
    target_arrive_ms: np.ndarray
    interacting_arrive_ms: np.ndarray

    def __len__(self) -> int:
        return int(self.labelled.shape[0])


def _state(runs: PathRuns | None, t_ms: float) -> tuple[float, int, float]:
    """(arrival ms or NaN, end code or -1, end ms or NaN) of the run holding ``t_ms``."""
    if runs is None:
        return np.nan, -1, np.nan
    k = runs.at(t_ms)
    if k < 0:
        return np.nan, -1, np.nan
    return float(runs.arrive_ms[k]), int(runs.end[k]), float(runs.end_ms[k])


def pair_passages(table: PassageTable, zone_ids: Sequence[str], target_ids: Sequence[object],
                  interacting_ids: Sequence[object], t_ms: Sequence[float]) -> PairPassages:
    """Who of each pair reaches the zone's CP first after ``t_ms`` (see the module docstring)."""
    n = len(t_ms)
    out = {k: np.full(n, np.nan) for k in ("first_ms", "target_arrive_ms", "interacting_arrive_ms")}
    labelled = np.zeros(n, dtype=bool)
    label_pass = np.zeros(n, dtype=bool)
    category = np.full(n, "", dtype=object)
    cache: dict[tuple[str, str, object, float], tuple[float, int, float]] = {}

    def state(zone: str, role: str, tid: object, t: float) -> tuple[float, int, float]:
        key = (zone, role, tid, t)
        if key not in cache:
            cache[key] = _state(table.run(zone, role, tid), t)
        return cache[key]

    for i, (z, tid, iid, t) in enumerate(zip(zone_ids, target_ids, interacting_ids, t_ms, strict=True)):
        t = float(t)
        a_t, end_t, e_t = state(str(z), "merging", tid, t)
        a_i, end_i, e_i = state(str(z), "circulating", iid, t)
        out["target_arrive_ms"][i], out["interacting_arrive_ms"][i] = a_t, a_i
        if end_t < 0 or end_i < 0:
            continue  # not on a run before the CP now: no pair to label
        if end_t == REACHES and end_i == REACHES:
            labelled[i], label_pass[i], cat, first = True, a_t < a_i, BOTH_REACH, min(a_t, a_i)
        elif end_t == REACHES and end_i == LEAVES:
            labelled[i], label_pass[i], cat, first = True, True, INTERACTING_LEAVES, a_t
        elif end_t == REACHES and a_t < e_i:  # I's track ends later, still before the CP
            labelled[i], label_pass[i], cat, first = True, True, INTERACTING_UNSEEN, a_t
        elif end_i == REACHES and a_i < e_t:  # T still before the CP then (it leaves, or its track ends, later)
            labelled[i], label_pass[i], cat, first = True, False, TARGET_UNSEEN, a_i
        else:
            continue
        category[i] = cat
        out["first_ms"][i] = first
    tta = (out["first_ms"] - np.asarray(t_ms, dtype=float)) / 1000.0
    return PairPassages(labelled, label_pass, out["first_ms"], tta, category.astype(str),
                        out["target_arrive_ms"], out["interacting_arrive_ms"])


@dataclass(eq=False)
class RouteSamples:
    """Samples of vehicles on circulating paths before the CP whose run's end is known: the route model's data.

    Per sample: ``file``, ``zone_id``, ``track_id``, ``t_ms``; the trailing windows ``s``, ``d``, ``v`` (N, W)
    on the zone's circulating path; ``leaves``: the run leaves the path before the CP (else it reaches the
    CP); ``s_leave``: where it was last on the path (m; NaN for ``leaves`` False).
    """

    file: np.ndarray
    zone_id: np.ndarray
    track_id: np.ndarray
    t_ms: np.ndarray
    s: np.ndarray
    d: np.ndarray
    v: np.ndarray
    leaves: np.ndarray
    s_leave: np.ndarray

    def __len__(self) -> int:
        return int(self.t_ms.shape[0])

    def subset(self, index: np.ndarray) -> RouteSamples:
        """The samples selected by ``index``."""
        return RouteSamples(**{k: v[index] for k, v in self.__dict__.items()})

    @classmethod
    def concat(cls, parts: Sequence[RouteSamples], window: int = 10) -> RouteSamples:
        """The samples of several parts, in order (no parts: none)."""
        if not parts:
            z = np.empty(0)
            zw = np.empty((0, window))
            return cls(np.empty(0, str), np.empty(0, str), z.astype(np.int64), z.astype(np.int64), zw, zw, zw,
                       z.astype(bool), z)
        return cls(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in parts[0].__dict__})


def route_samples(table: PassageTable, file: str, window: int = 10, stride: int = 2,
                  max_dist_m: float = 60.0) -> RouteSamples:
    """Every ``stride``-th sample of the circulating runs that reach the CP or leave the path before it.

    Samples within ``max_dist_m`` before the CP whose trailing ``window`` samples lie in the same run.
    """
    parts: dict[str, list] = {k: [] for k in ("zone_id", "track_id", "t_ms", "s", "d", "v", "leaves", "s_leave")}
    for (zone, role, tid), r in table.runs.items():
        if role != "circulating":
            continue
        known = (r.end == REACHES) | (r.end == LEAVES)
        with np.errstate(invalid="ignore"):
            ok = known & (r.s >= -max_dist_m)
        idx = np.flatnonzero(ok)
        idx = idx[idx >= window - 1]
        if idx.size == 0:
            continue
        # the window's first sample must be in the same run (the same end time)
        same = r.end_ms[idx - window + 1] == r.end_ms[idx]
        idx = idx[same][::stride]
        if idx.size == 0:
            continue
        rows = idx[:, None] + np.arange(-window + 1, 1)[None, :]
        leave_at = np.searchsorted(r.t_ms, r.end_ms[idx])
        leaves = r.end[idx] == LEAVES
        parts["zone_id"].append(np.full(idx.size, zone))
        parts["track_id"].append(np.full(idx.size, tid, dtype=np.int64))
        parts["t_ms"].append(r.t_ms[idx].astype(np.int64))
        parts["s"].append(r.s[rows])
        parts["d"].append(r.d[rows])
        parts["v"].append(r.v[rows])
        parts["leaves"].append(leaves)
        parts["s_leave"].append(np.where(leaves, r.s[np.minimum(leave_at, r.s.size - 1)], np.nan))
    if not parts["t_ms"]:
        return RouteSamples.concat([], window)
    n = sum(a.size for a in parts["t_ms"])
    return RouteSamples(file=np.full(n, file), **{k: np.concatenate(v) for k, v in parts.items()})


def route_columns(samples: RouteSamples, exits: Mapping[str, tuple[PathExit, ...]]) -> tuple[np.ndarray, ...]:
    """(exit_gap (N, K), exit_cues (N, 3), speed (N,)) of route samples, zone by zone (``exits``: zone id ->
    the zone's circulating path's exits, :attr:`cpt_predictor.scene.conflicts.ConflictZone.circulating_exits`)."""
    n = len(samples)
    gap = np.full((n, MAX_EXITS), np.inf)
    cues = np.full((n, len(CUE_COLUMNS)), np.nan)
    for zone in np.unique(samples.zone_id):
        rows = np.flatnonzero(samples.zone_id == zone)
        f = route_features(exits.get(str(zone), ()), samples.s[rows], samples.d[rows], samples.v[rows])
        gap[rows] = f.gap
        cues[rows] = np.column_stack([f.outward, f.heading, f.between])
    return gap, cues, samples.v[:, -1].copy()


def route_model_data(samples: RouteSamples, exits: Mapping[str, tuple[PathExit, ...]]) -> RouteData:
    """The route model's data (:func:`cpt_predictor.pair.route_fit.route_data`) of route samples."""
    gap, cues, speed = route_columns(samples, exits)
    return route_data(gap, cues, speed, samples.s[:, -1], samples.leaves, samples.s_leave)
