"""The predictor core shared by the ROS node and ``cpt-predictor predict``.

It takes timestamped object states (id, t, x, y, heading, speed) one frame at a time and
returns, for every active pair, the history windows the CPT model needs; it knows nothing of
ROS or of CSV files.  Same input, same numbers, online and offline.

Per frame (:meth:`Predictor.step`):

1. each state is validated (finite values, a stamp newer than the object's last one) —
   rejected states are counted by reason in :attr:`Predictor.rejected`, never raised;
2. the object's bounded history is updated and, for every reference path of the scene, the
   path tracker (position + heading, with hysteresis) says whether it drives on the path and
   where (Frenet s relative to the conflict point);
3. pairs are formed per conflict zone: a target on the merging path at most
   ``max_target_dist_m`` before the conflict point and an interacting vehicle on the circulating
   path at most ``max_interacting_dist_m`` before it, neither past it, both seen at this frame
   and with a complete trailing window (``window`` samples at ``dt_ms`` spacing, 1 s by default);
4. the windows of all active pairs are returned together (:class:`FrameResult`), ready for
   :class:`cpt_predictor.online.warm_starts.StreamPredictor` (the node, ``predict``) or
   :func:`cpt_predictor.pair.pair_model.predict_windows` (one frame on its own, cold).

The predictor trusts the order of the frames it is given: which stamps form a frame, and when time
jumps (a looped bag), is the frame assembler's business (:mod:`cpt_predictor.online.frame_assembler`), which
calls :meth:`Predictor.reset`.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import islice
from typing import Protocol

import numpy as np

from cpt_predictor.formats.prediction_rows import PairKey
from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.pair.pair_model import PairWindows
from cpt_predictor.pair.window import DT_MS, WINDOW
from cpt_predictor.scene.conflicts import DEFAULT_BEFORE_CIRCULATING, DEFAULT_BEFORE_MERGING
from cpt_predictor.scene.routes import ExitSet, PathExit, exit_set, exit_tables, route_features_of_rows

__all__ = ["FrameColumns", "FrameResult", "ObjectState", "PairKey", "PathTracker", "Predictor", "PredictorConfig",
           "ZonePaths", "value_problem"]


def value_problem(state: ObjectState) -> str | None:
    """Why the values of an observation are unusable (``non_finite_pose`` / ``non_finite_speed``), or None.

    The one value check of every input path (the predictor's own, the frame assembler's); a speed of
    nan means "unknown" (a pose), not an error.
    """
    isfinite = math.isfinite
    if not (isfinite(state.x) and isfinite(state.y) and isfinite(state.heading)):
        return "non_finite_pose"
    if not (isfinite(state.speed) or math.isnan(state.speed)):
        return "non_finite_speed"
    return None


@dataclass(frozen=True)
class FrameColumns:
    """The pairs of one frame before they are windows (:attr:`Predictor.deferred_windows`): per pair its zone's
    row among the predictor's zones, T's and I's series (s relative to the zone's conflict point) and I's
    lateral offsets."""

    zone: np.ndarray  # (B,) int
    s_T: np.ndarray  # (B, W)
    v_T: np.ndarray
    s_I: np.ndarray
    v_I: np.ndarray
    d_I: np.ndarray

    def __len__(self) -> int:
        """Number of pairs."""
        return int(self.zone.shape[0])


@dataclass
class FrameResult:
    """The active pairs of one frame and their windows (``windows`` is None when there are none; their
    :class:`FrameColumns` with :attr:`Predictor.deferred_windows`)."""

    t_ms: int
    keys: list[PairKey]
    windows: PairWindows | FrameColumns | None
    n_objects: int = 0
    rejected: Counter[str] = field(default_factory=Counter)


class PathTracker(Protocol):
    """Online path assignment of many objects to one reference path, one frame at a time.

    ``update`` takes the objects seen in a frame and returns, per object, whether it drives on
    the path and its Frenet s; the tracker keeps each object's hysteresis state
    (see :class:`cpt_predictor.scene.assignment.PathTracker` for the single-object version).
    """

    def update(self, ids: list[str], xy: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, ...]:
        """(on (n,), s (n,)) or (on, s, d (n,)) for the next sample of each object in ``ids`` (d: the lateral
        offset, m, left positive; without it the route cues of the interacting vehicle are unknown)."""
        ...

    def forget(self, object_id: str) -> None:
        """Drop an object's state."""
        ...

    def reset(self) -> None:
        """Drop every object's state."""
        ...


@dataclass(frozen=True)
class ZonePaths:
    """What the predictor needs of a conflict zone.

    ``merging_key`` / ``circulating_key`` name the trackers of its two paths; zones whose paths share
    a polyline share its tracker, and the zone's s is the tracker's s minus ``*_offset`` (the
    difference of the two paths' conflict points along the polyline).
    """

    zone_id: str
    merging_key: str
    circulating_key: str
    stop_line_s: float
    merging_offset: float = 0.0
    circulating_offset: float = 0.0
    #: the circulating path's exits before the conflict point (:func:`cpt_predictor.scene.routes.scene_exits`;
    #: s on the zone's own path, i.e. the tracker's s minus ``circulating_offset``)
    exits: tuple[PathExit, ...] = ()

    @property
    def exit_table(self) -> ExitSet:
        """The exits as arrays (:func:`cpt_predictor.scene.routes.exit_set`, built once)."""
        return exit_set(self.exits)


@dataclass
class PredictorConfig:
    """Tunable thresholds of the predictor (defaults cover the paper's case study)."""

    window: int = WINDOW
    dt_ms: int = DT_MS
    #: Pair ranges (m before the conflict point): the lengths the scene's reference paths cover before
    #: it (:data:`~cpt_predictor.scene.conflicts.DEFAULT_BEFORE_MERGING` / ``_CIRCULATING``).  The one
    #: source of these defaults: the node's parameters, ``predict`` and the training cases use them.
    max_target_dist_m: float = DEFAULT_BEFORE_MERGING
    max_interacting_dist_m: float = DEFAULT_BEFORE_CIRCULATING
    #: An object is current at a frame if its last sample is at most this much older (ms).
    sync_tol_ms: int = 50
    #: Objects not seen for this long are forgotten (ms).
    stale_ms: int = 1000
    #: Largest gap between two samples inside a window (ms); larger gaps make the window incomplete.
    max_gap_ms: int = 250


@dataclass
class _Track:
    """One object's bounded history and per-path trackers."""

    times: deque[int]
    speeds: deque[float]
    xy: deque[tuple[float, float]]
    #: Per path the object is on now: s of the current run of on-path samples (latest last).
    #: A path the object is not on has no entry: an off-path sample ends the run.
    s: dict[str, deque[float]]
    #: ... and its lateral offset d on the path (NaN where the tracker gave none)
    d: dict[str, deque[float]]
    #: Per path: how many of the latest samples in a row are on the path (0 if absent).
    on_run: dict[str, int]
    #: The object's id.
    object_id: str = ""
    #: How many of the latest samples in a row are ``dt_ms`` apart (1 for a single sample).
    regular_run: int = 0


class Predictor:
    """Per-object history, path assignment and pair formation (no ROS, no files)."""

    def __init__(
        self,
        zones: list[ZonePaths],
        trackers: dict[str, PathTracker],
        config: PredictorConfig | None = None,
    ) -> None:
        """``trackers`` maps each path key of ``zones`` to its (many-object) path tracker."""
        self.zones = list(zones)
        self.trackers = dict(trackers)
        for z in self.zones:
            for key in (z.merging_key, z.circulating_key):
                if key not in self.trackers:
                    raise ValueError(f"zone {z.zone_id}: no path tracker for path {key!r}")
        self.config = config or PredictorConfig()
        #: the zones' exits side by side and their stop lines (row z: zone z), for a frame's pairs at once
        self._exit_tables = exit_tables([z.exit_table for z in self.zones])
        self._stop_lines = np.array([z.stop_line_s for z in self.zones], dtype=float)
        self._tracker_keys = list(self.trackers)
        self._zone_keys = _ZoneKeys.of(self.zones, self._tracker_keys)
        # Trackers that are updated together (a ``group`` with ``update(ids, xy, heading) -> {key: (on, s)}``,
        # e.g. :class:`cpt_predictor.online.scene_predictor.PathGroup`): one call per group and frame.
        groups = {id(g): g for g in (getattr(t, "group", None) for t in self.trackers.values()) if g is not None}
        self._groups = [g for g in groups.values()
                        if all(self.trackers.get(k) is t for k, t in zip(g.keys, g.trackers, strict=True))]
        self.history_len = self.config.window + 4
        self.tracks: dict[str, _Track] = {}
        #: Per path key: the tracks currently on that path (those with a run of on-path samples).
        self._on_path: dict[str, dict[str, _Track]] = {key: {} for key in self.trackers}
        self.rejected: Counter[str] = Counter()
        self.last_t_ms: int | None = None
        self.resets = 0
        #: True: a frame's ``FrameResult.windows`` are its pairs' :class:`FrameColumns`, made into windows later,
        #: many frames in one call (:meth:`windows_of`: the same numbers; ``predict``'s replay)
        self.deferred_windows = False

    def windows_of(self, frames: Sequence[FrameColumns]) -> PairWindows:
        """The :class:`~cpt_predictor.pair.pair_model.PairWindows` of the pairs of some frames' columns, in order.

        The route cues of I against its path's exits are computed for every pair at once (row by row the same
        numbers: :func:`~cpt_predictor.scene.routes.route_features_of_rows`).
        """
        c = frames[0] if len(frames) == 1 else FrameColumns(
            *(np.concatenate([getattr(f, name) for f in frames]) for name in FrameColumns.__dataclass_fields__))
        route = route_features_of_rows(self._exit_tables, c.zone, c.s_I, c.d_I, c.v_I)
        return PairWindows(s_T=c.s_T, v_T=c.v_T, s_I=c.s_I, v_I=c.v_I, stop_line_s=self._stop_lines[c.zone],
                           exit_gap=route.gap, exit_cues=np.column_stack([route.outward, route.heading, route.between]))

    # -- input ------------------------------------------------------------------------------

    def _new_track(self, object_id: str = "") -> _Track:
        n = self.history_len
        return _Track(
            times=deque(maxlen=n),
            speeds=deque(maxlen=n),
            xy=deque(maxlen=n),
            s={},
            d={},
            on_run={},
            object_id=object_id,
        )

    def _forget(self, object_id: str) -> None:
        """Drop one object's history and path runs (not its trackers' state)."""
        track = self.tracks.pop(object_id)
        for key in track.s:
            self._on_path.setdefault(key, {}).pop(object_id, None)

    def reset(self) -> None:
        """Forget every object (e.g. when time jumps backwards)."""
        self.tracks.clear()
        for members in self._on_path.values():
            members.clear()
        for tracker in self.trackers.values():
            tracker.reset()
        self.last_t_ms = None
        self.resets += 1

    def _reject(self, reason: str, counts: Counter[str]) -> None:
        self.rejected[reason] += 1
        counts[reason] += 1

    def _accept(self, state: ObjectState, counts: Counter[str]) -> _Track | None:
        """Validate one observation and append its time, position and speed; None if rejected."""
        problem = value_problem(state)
        if problem is not None:
            self._reject(problem, counts)
            return None
        speed = state.speed
        track = self.tracks.get(state.object_id)
        if track is None:
            track = self.tracks[state.object_id] = self._new_track(state.object_id)
        times = track.times
        if times:
            last = times[-1]
            if state.t_ms == last:
                self._reject("duplicate_stamp", counts)
                return None
            if state.t_ms < last:
                self._reject("out_of_order_stamp", counts)
                return None
            track.regular_run = track.regular_run + 1 if state.t_ms - last == self.config.dt_ms else 1
            if math.isnan(speed):
                # No reported speed (e.g. PoseStamped input): estimate from the last position.
                px, py = track.xy[-1]
                speed = math.hypot(state.x - px, state.y - py) / ((state.t_ms - last) / 1000.0)
                if math.isnan(track.speeds[-1]):
                    track.speeds[-1] = speed  # the first sample had no estimate: use the first difference
        else:
            track.regular_run = 1
        times.append(int(state.t_ms))
        track.speeds.append(abs(speed))
        track.xy.append((state.x, state.y))
        return track

    def add_frame(
        self,
        states: Iterable[ObjectState],
        counts: Counter[str] | None = None,
        on_paths: Iterable[dict[str, float | tuple[float, float]]] | None = None,
    ) -> int:
        """Add the observations of one frame; returns how many were accepted (rejections counted).

        The path trackers run once per path over all accepted objects (vectorized).
        ``on_paths`` (per state: {path key: s or (s, d)} of the paths it is on) supplies the assignment
        precomputed offline by the time-series version of the trackers instead (identical results).
        """
        counts = counts if counts is not None else Counter()
        states = list(states)
        pre = list(on_paths) if on_paths is not None else None
        accepted: list[tuple[ObjectState, _Track, dict[str, float] | None]] = []
        seen: set[str] = set()
        for i, st in enumerate(states):
            if st.object_id in seen:
                self._reject("duplicate_stamp", counts)
                continue
            track = self._accept(st, counts)
            if track is not None:
                seen.add(st.object_id)
                accepted.append((st, track, pre[i] if pre is not None else None))
        if not accepted:
            return 0
        if pre is not None:
            for _, track, op in accepted:
                self._append_paths(track, op)
            return len(accepted)
        ids = [st.object_id for st, _, _ in accepted]
        xy = np.array([(st.x, st.y) for st, _, _ in accepted], dtype=float)
        heading = np.array([st.heading for st, _, _ in accepted], dtype=float)
        now: list[dict[str, float | tuple[float, float]]] = [{} for _ in accepted]
        grouped: dict[str, tuple[np.ndarray, ...]] = {}
        for group in self._groups:
            grouped.update(group.update(ids, xy, heading))
        for key, tracker in self.trackers.items():
            res = grouped[key] if key in grouped else tracker.update(ids, xy, heading)
            on, s = res[0], res[1]
            rows = np.flatnonzero(on).tolist()
            if len(res) > 2:
                for i, s_i, d_i in zip(rows, s[on].tolist(), res[2][on].tolist(), strict=True):
                    now[i][key] = (s_i, d_i)
            else:
                for i, s_i in zip(rows, s[on].tolist(), strict=True):
                    now[i][key] = s_i
        for (_, track, _), op in zip(accepted, now, strict=True):
            self._append_paths(track, op)
        return len(accepted)

    def _append_paths(self, track: _Track, on_paths: dict[str, float | tuple[float, float]]) -> None:
        """Extend the on-path runs of the paths in ``on_paths`` (s, or (s, d)); end the others."""
        runs, lateral = track.s, track.d
        if runs:
            for key in [k for k in runs if k not in on_paths]:
                del runs[key]
                del lateral[key]
                del track.on_run[key]
                self._on_path[key].pop(track.object_id, None)
        nan = math.nan
        for key, s in on_paths.items():
            run = runs.get(key)
            if run is None:
                run = runs[key] = deque(maxlen=self.history_len)
                lateral[key] = deque(maxlen=self.history_len)
                track.on_run[key] = 0
                self._on_path.setdefault(key, {})[track.object_id] = track
            if isinstance(s, tuple):
                run.append(s[0])
                lateral[key].append(s[1])
            else:
                run.append(s)
                lateral[key].append(nan)
            track.on_run[key] += 1

    # -- frames -----------------------------------------------------------------------------

    def _window(self, track: _Track, key: str, t_ms: int) -> tuple[Sequence[float], ...] | None:
        """(s, v, d) on the window grid ending at ``t_ms``, or None if the window is incomplete.

        The grid is ``t_ms - dt * (W-1 .. 0)``; values are linearly interpolated between samples
        (exact at samples, so regular 10 Hz data is taken as it is).  Incomplete: the object is not
        current (last sample older than ``sync_tol_ms``), its history does not reach the grid's
        start, a gap inside exceeds ``max_gap_ms``, or it was off the path at any sample inside.
        ``d``, the lateral offset on the path, may be NaN (a tracker that gives none); it does not make a
        window incomplete.  Lists of floats in the common case of regular sampling (they are stacked per
        frame), arrays else.
        """
        cfg = self.config
        W, times = cfg.window, track.times
        n = len(times)
        last = times[-1]
        if t_ms - last > cfg.sync_tol_ms or n < 2:
            return None
        start = t_ms - cfg.dt_ms * (W - 1)
        run = track.s.get(key)
        if run is None:
            return None
        m = len(run)
        lateral = track.d[key]
        if last == t_ms and track.regular_run >= W and track.on_run[key] >= W and times[n - W] == start:
            # Regular sampling (the common case): the last W samples are the grid.
            s = list(islice(run, m - W, m))
            v = list(islice(track.speeds, n - W, n))
            isfinite = math.isfinite
            if not (all(map(isfinite, s)) and all(map(isfinite, v))):
                return None
            return s, v, list(islice(lateral, m - W, m))
        times_a = np.fromiter(times, dtype=np.int64, count=n)
        grid = np.minimum(start + cfg.dt_ms * np.arange(W), last)  # within sync_tol of the last sample: use it
        first = int(np.searchsorted(times_a, grid[0], side="right")) - 1
        if first < 0 or track.on_run[key] < n - first or m < n - first:
            return None
        span = times_a[first:]
        if len(span) > 1 and int(np.max(np.diff(span))) > cfg.max_gap_ms:
            return None
        s = np.interp(grid, span, np.fromiter(run, dtype=float, count=m)[m - (n - first):])
        v = np.interp(grid, span, np.fromiter(track.speeds, dtype=float, count=n)[first:])
        if not (np.isfinite(s).all() and np.isfinite(v).all()):
            return None
        d = np.interp(grid, span, np.fromiter(lateral, dtype=float, count=m)[m - (n - first):])
        return s, v, d

    def step(
        self,
        t_ms: int,
        states: Iterable[ObjectState],
        on_paths: Iterable[dict[str, float | tuple[float, float]]] | None = None,
    ) -> FrameResult:
        """Add the states of one frame (stamp ``t_ms``) and return the frame's active pairs.

        Frames come in stamp order; a state older than its object's last is rejected
        (``out_of_order_stamp``), never a reason to reset (see the module's docstring).
        """
        cfg = self.config
        counts: Counter[str] = Counter()
        self.last_t_ms = t_ms if self.last_t_ms is None else max(self.last_t_ms, t_ms)
        self.add_frame(states, counts, on_paths)
        for oid in [o for o, tr in self.tracks.items() if not tr.times or t_ms - tr.times[-1] > cfg.stale_ms]:
            self._forget(oid)
            for tracker in self.trackers.values():
                tracker.forget(oid)
        return self.pairs_at(t_ms, counts)

    def pairs_at(self, t_ms: int, counts: Counter[str] | None = None) -> FrameResult:
        """The active pairs and their windows at ``t_ms`` from the current histories.

        One pair per (target, interacting vehicle): where the two meet at several zones (the routes
        of a junction, or zones sharing a merging path) the zone whose conflict point the target is
        nearest to is kept (then the interacting vehicle's, then the zone order).  The zones' candidates
        are found with arrays over every (zone, object on its path) of the frame at once (the range tests
        on the latest s, then on the window's), the same pairs in the same order as trying each zone's
        targets against its interacting vehicles in turn.
        """
        cfg = self.config
        t_int = int(t_ms)
        entries = _FrameEntries(self, t_ms)
        keys: list[PairKey] = []
        windows = None
        zk = self._zone_keys
        targets = entries.in_range(zk.merging, zk.merging_offset, cfg.max_target_dist_m)
        if targets is not None:
            t_mask, t_rel = targets
            others = entries.in_range(zk.circulating, zk.circulating_offset, cfg.max_interacting_dist_m,
                                      t_mask.any(axis=1))
            if others is not None:
                chosen = _best_pairs(t_mask, t_rel, *others, entries.objects)
                if chosen is not None:
                    z, te, ie = chosen
                    zones, ids = self.zones, entries.ids
                    keys = [PairKey(zones[zi].zone_id, ids[t], ids[i], t_int)
                            for zi, t, i in zip(z.tolist(), te.tolist(), ie.tolist(), strict=True)]
                    wins = entries.windows
                    tw = [wins[e] for e in te.tolist()]
                    iw = [wins[e] for e in ie.tolist()]
                    cols = {"s_T": np.array([w[0] for w in tw], dtype=float) - zk.merging_offset[z][:, None],
                            "v_T": np.array([w[1] for w in tw], dtype=float),
                            "s_I": np.array([w[0] for w in iw], dtype=float) - zk.circulating_offset[z][:, None],
                            "v_I": np.array([w[1] for w in iw], dtype=float)}
                    columns = FrameColumns(z, cols["s_T"], cols["v_T"], cols["s_I"], cols["v_I"],
                                           np.array([w[2] for w in iw], dtype=float))
                    windows = columns if self.deferred_windows else self.windows_of([columns])
        return FrameResult(t_ms=int(t_ms), keys=keys, windows=windows, n_objects=len(self.tracks),
                           rejected=counts if counts is not None else Counter())


@dataclass(frozen=True)
class _ZoneKeys:
    """Per zone (row z): the index of its merging / circulating tracker among the predictor's and the offsets."""

    merging: np.ndarray
    merging_offset: np.ndarray
    circulating: np.ndarray
    circulating_offset: np.ndarray

    @classmethod
    def of(cls, zones: Sequence[ZonePaths], tracker_keys: Sequence[str]) -> _ZoneKeys:
        """The arrays of ``zones`` (tracker keys numbered in ``tracker_keys``' order)."""
        index = {k: i for i, k in enumerate(tracker_keys)}

        def arr(values: list, dtype: type) -> np.ndarray:
            return np.array(values, dtype=dtype).reshape(len(zones))

        return cls(arr([index[z.merging_key] for z in zones], np.int64),
                   arr([z.merging_offset for z in zones], float),
                   arr([index[z.circulating_key] for z in zones], np.int64),
                   arr([z.circulating_offset for z in zones], float))


class _FrameEntries:
    """One frame's (tracker, object on its path) entries, by tracker then object id, and their windows.

    A window (:meth:`Predictor._window`) is computed the first time an entry passes a zone's range test
    on its latest s, once per frame, as a dict of (object, tracker) windows would.
    """

    def __init__(self, predictor: Predictor, t_ms: int) -> None:
        self.predictor, self.t_ms = predictor, t_ms
        key_of: list[int] = []
        s_last: list[float] = []
        self.ids: list[str] = []
        self.tracks: list[_Track] = []
        self.keys: list[str] = []
        on_path = predictor._on_path
        for k, key in enumerate(predictor._tracker_keys):
            members = on_path.get(key)
            if not members:
                continue
            oids = sorted(members)
            tracks = [members[oid] for oid in oids]
            key_of.extend([k] * len(oids))
            s_last.extend([track.s[key][-1] for track in tracks])
            self.ids.extend(oids)
            self.tracks.extend(tracks)
            self.keys.extend([key] * len(oids))
        numbers: dict[str, int] = {}
        #: per entry: its object's number in this frame (an object on several paths: one number)
        self.objects = np.array([numbers.setdefault(oid, len(numbers)) for oid in self.ids], dtype=np.int64)
        self.key_of = np.array(key_of, dtype=np.int64)
        self.s_last = np.array(s_last, dtype=float)
        #: per entry: its window's s at ``t_ms`` (inf: none, or not computed: never in range)
        self.s_end = np.full(len(self.ids), np.inf)
        self.windows: list[tuple[Sequence[float], ...] | None] = [None] * len(self.ids)
        self._done = np.zeros(len(self.ids), dtype=bool)

    def in_range(self, key: np.ndarray, offset: np.ndarray, max_dist: float, zones: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray] | None:
        """(mask (Z, E): entry e is a candidate of zone z; its window's s relative to z's conflict point), or None.

        A candidate is on the zone's tracker ``key[z]``, within ``max_dist`` before the conflict point
        (s - ``offset[z]`` in [-max_dist, 0)) by its latest s and by its window's; only the ``zones`` (Z,) rows
        (None: all).
        """
        if not len(self.ids) or (zones is not None and not zones.any()):
            return None
        rel = self.s_last[None, :] - offset[:, None]
        mask = (self.key_of[None, :] == key[:, None]) & (-max_dist <= rel) & (rel < 0.0)
        if zones is not None:
            mask &= zones[:, None]
        need = np.flatnonzero(mask.any(axis=0) & ~self._done)
        if need.size:
            window, t_ms, windows = self.predictor._window, self.t_ms, self.windows
            tracks, keys = self.tracks, self.keys
            got, ends = [], []
            for e in need.tolist():
                w = windows[e] = window(tracks[e], keys[e], t_ms)
                if w is not None:
                    got.append(e)
                    ends.append(w[0][-1])
            if got:
                self.s_end[got] = ends
            self._done[need] = True
        rel = self.s_end[None, :] - offset[:, None]
        mask &= (-max_dist <= rel) & (rel < 0.0)  # inf: no window, never a candidate
        return (mask, rel) if mask.any() else None


def _best_pairs(t_mask: np.ndarray, t_rel: np.ndarray, i_mask: np.ndarray, i_rel: np.ndarray, objects: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(zone, target entry, interacting entry) of each pair kept, in the order the pairs were first met.

    The pairs are met zone by zone, each zone's targets in turn against its interacting vehicles (not
    an object with itself); of a (target, interacting) pair met at several zones the one with the least
    (-s_T, -s_I) is kept (the target nearest to its conflict point, then I; ties: the first met).
    """
    tz, te = np.nonzero(t_mask)  # by zone, then entry
    oz, oe = np.nonzero(i_mask)
    n_other = np.bincount(oz, minlength=t_mask.shape[0])
    first_other = np.cumsum(n_other) - n_other
    reps = n_other[tz]
    total = int(reps.sum())
    if total == 0:
        return None
    pt = np.repeat(np.arange(len(te)), reps)  # each target once per interacting vehicle of its zone
    pz = tz[pt]
    po = first_other[pz] + np.arange(total) - np.repeat(np.cumsum(reps) - reps, reps)
    t_e, i_e = te[pt], oe[po]
    keep = np.flatnonzero(objects[t_e] != objects[i_e])
    if not keep.size:
        return None
    pz, t_e, i_e = pz[keep], t_e[keep], i_e[keep]
    code = objects[t_e] * (int(objects.max()) + 1) + objects[i_e]
    sc = np.sort(code)
    if not (sc[1:] == sc[:-1]).any():  # every pair met once (the common case): all of them, as met
        return pz, t_e, i_e
    met = np.arange(len(code))
    order = np.lexsort((met, -i_rel[pz, i_e], -t_rel[pz, t_e], code))
    sc = code[order]
    starts = np.flatnonzero(np.r_[True, sc[1:] != sc[:-1]])
    best = order[starts]
    first = np.minimum.reduceat(order, starts)  # the pair's first meeting: its place in the frame's order
    best = best[np.argsort(first, kind="stable")]
    return pz[best], t_e[best], i_e[best]
