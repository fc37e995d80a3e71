"""Frames from a stream of observations: the node's input logic, without ROS.

A tracker publishes one observation per object and time step, on one topic (``odometry``) or on one
topic per object (``pose``), with no message that says "the frame is complete".  The
:class:`FrameAssembler` takes the observations one at a time (:meth:`FrameAssembler.add`) and hands
back each frame once it can get no more observations, in stamp order, already run through the
:class:`~cpt_predictor.online.predictor.Predictor` (:class:`AssembledFrame`).  It holds every rule about
stamps and time; the node only decodes messages, calls it and publishes.

Checks, in order (each rejection is counted by its reason in :attr:`FrameAssembler.rejected` and
reported to the ``report`` callback, which the node throttles into warnings; the moves of the time
line below are events, counted apart in :attr:`FrameAssembler.events` and reported to ``report_event``):

1. the object id: ``missing_object_id`` (empty), ``object_id_too_long``;
2. the stamp: ``zero_stamp`` (unset, or before the epoch), ``stamp_ahead_of_clock`` (more than
   ``max_stamp_ahead_ms`` ahead of the node's clock, sim or wall, when one is given);
3. the values: ``wrong_frame_id``, ``non_finite_pose`` / ``non_finite_speed``
   (:func:`~cpt_predictor.online.predictor.value_problem`), ``off_map`` (a finite position outside the
   map's box);
4. the time line (below); then ``duplicate_stamp`` for a second observation of an object in a frame.

Checks 1-3 look at the observation alone (:mod:`cpt_predictor.online.observation_checks`); the ego
vehicle's samples are kept and joined to the frames by :mod:`cpt_predictor.online.ego_buffer`; the
thresholds are :class:`~cpt_predictor.online.assembler_config.AssemblerConfig`.

When is a frame complete?  On one topic (``single_stream``) as soon as a later stamp arrives; with
per-object topics once every object of the previous frame has reported this stamp or a later one;
in both styles once every object of the previous frame is in it, and otherwise after
``frame_quiet_ms`` without an observation for it (:meth:`FrameAssembler.quiet_frames`; an object
that vanished).  An observation whose frame was processed already is added to its object's history
without a prediction at that stamp (``late_added``).

The time line
-------------
The frames' stamps form one time line; ``latest`` is its newest stamp.  An observation within
``time_jump_ms`` of it, or behind it but after its object's own last stamp (a per-object topic
drained late), is on the line.  Any other observation is *held* for its object, never used to
move or clear anything by itself:

* ``stamp_far_ahead``: more than ``time_jump_ms`` ahead of ``latest``;
* ``stamp_far_behind``: more than ``time_jump_ms`` behind ``latest`` from an object with no history
  (a run of them that leads onto the line, a new object's topic drained late, goes into its history);
* ``object_time_jumped_back``: more than ``time_jump_ms`` behind its own object's last stamp.

One object's clock never moves the line: that is its own problem, and its held observations count
under their reason when they are dropped (its next observation on the line, or the object falls
silent).  The line moves only

* when the clock itself jumps back by more than ``time_jump_ms`` (a looped bag republishing
  ``/clock``): every history is cleared (``time_jumped_back``); or
* when the tracked objects jump together: a group of objects, each with a run of held observations
  in order (each within ``time_jump_ms`` of the one before) that has lasted ``jump_confirm_ms`` of
  wall time with no observation of it on the line (a track that left the line, not a burst of
  noise), whose latest stamps lie within ``time_jump_ms`` of each other, outnumbers the objects that
  sent an observation on the line since the group's first held one.  Backwards that clears every
  history (``time_jumped_back``), forwards it does not (the old samples age out); either way the
  held observations near the new line are released, in stamp order, as if they had arrived on it:
  nothing of a real jump is lost.

A flood of single observations with random stamps and ids (a fuzzer, a broken tracker) therefore
never blinds the stream, and a looped bag or a forward seek costs ``jump_confirm_ms`` of latency
(the held observations are then processed at once).
"""

from __future__ import annotations

import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field

from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.online.assembler_config import AssemblerConfig
from cpt_predictor.online.ego_buffer import EgoBuffer
from cpt_predictor.online.observation_checks import observation_problem
from cpt_predictor.online.predictor import FrameResult, Predictor

__all__ = ["AssembledFrame", "AssemblerConfig", "FrameAssembler", "Report"]

#: Report callback: (reason, detail) of a rejection, or (name, detail) of a time-line event.
Report = Callable[[str, str], None]
#: Runs off the line kept per object: a real one survives a fuzzer's noise with the same id between
#: two of its observations as long as fewer noise runs than this start meanwhile.
_MAX_RUNS = 64


@dataclass
class AssembledFrame:
    """A complete frame: its observations and what the predictor made of them."""

    stamp_ms: int
    states: dict[str, ObjectState]
    #: The predictor's result; None if it raised (reported as ``internal_error``).
    result: FrameResult | None
    #: Wall time (monotonic ns) of the frame's last observation.
    arrived_ns: int
    #: Wall time the predictor took (ms).
    step_ms: float = 0.0


@dataclass
class _Run:
    """Consecutive off-line observations of one object that could be a track on another time line."""

    reason: str
    #: Wall time (ns) of its first observation.
    since_ns: int
    states: deque[ObjectState] = field(default_factory=deque)
    #: Per state, its place when released: (the object's newest held stamp when it came, arrival number),
    #: so that a released stream keeps each object's own order of arrival (a stale copy stays stale).
    order: deque[tuple[int, int]] = field(default_factory=deque)

    def continued_by(self, t_ms: int, jump_ms: int) -> bool:
        """Whether a stamp continues this run (later, and within ``jump_ms``)."""
        last = self.states[-1].t_ms
        return last < t_ms <= last + jump_ms


@dataclass
class _Object:
    """What the assembler remembers of one object."""

    object_id: str
    #: Its latest accepted stamp on the time line (0: none yet); per-object topics: it has reported up to here.
    last_ms: int = 0
    #: Wall time (ns) of its last observation of any kind.
    seen_ns: int = 0
    #: Wall time (ns) of its last observation on the time line.
    on_line_ns: int = -1
    #: Its runs of off-line observations (each in order, each within ``time_jump_ms`` of the one before).
    runs: list[_Run] = field(default_factory=list)
    #: The newest stamp of its held observations.
    held_high_ms: int = 0


class FrameAssembler:
    """Observations in, complete frames out (see the module's docstring for the rules)."""

    def __init__(self, predictor: Predictor, config: AssemblerConfig | None = None,
                 report: Report | None = None, report_event: Report | None = None) -> None:
        """``report(reason, detail)`` hears every rejection (the node logs them, throttled),
        ``report_event(name, detail)`` every move of the time line (logged)."""
        self.predictor = predictor
        self.config = config or AssemblerConfig()
        self._report = report or (lambda reason, detail: None)
        self._report_event = report_event or (lambda name, detail: None)
        #: Rejected observations by reason.
        self.rejected: Counter[str] = Counter()
        #: Moves of the time line: ``time_jumped_back`` (every history cleared), ``time_jumped_forward``.
        self.events: Counter[str] = Counter()
        #: Observations added to a history after their frame was processed.
        self.late_added = 0
        #: Frames waiting for more observations: stamp -> {object id: state}.
        self.pending: dict[int, dict[str, ObjectState]] = {}
        self._arrived: dict[int, int] = {}
        #: Per pending stamp: since when (ns) an observation could have come for it and none did.
        self._quiet_since: dict[int, int] = {}
        self.last_processed_ms: int | None = None
        #: Objects of the last processed frame: the next is complete when all have reported.
        self.expected: set[str] = set()
        self.objects: dict[str, _Object] = {}
        #: Objects with at least two held observations (candidates of a jump together).
        self._tracks_off_line: set[str] = set()
        self._clock_high_ms: int | None = None
        self._arrivals = 0
        #: The ego's latest observations (:meth:`add_ego`).
        self._ego = EgoBuffer(self.config.ego_sync_ms)
        #: The ego joined the last processed frame: the next waits for its sample.
        self._ego_expected = False
        self._next_sweep_ns = 0

    # -- the clock and the time line's newest stamp -----------------------------------------

    def latest_ms(self) -> int | None:
        """The newest stamp of the time line (processed or pending), None before the first."""
        newest = max(self.pending) if self.pending else None
        if self.last_processed_ms is None:
            return newest
        return self.last_processed_ms if newest is None else max(newest, self.last_processed_ms)

    def _clear(self, out: list[AssembledFrame], detail: str, now_ns: int) -> None:
        """Process what is pending (it belonged to the old line), then clear every history."""
        self._process_up_to(None, out, now_ns)
        for obj in self.objects.values():
            self._drop_runs(obj)
        self.objects.clear()
        self._tracks_off_line.clear()
        self.pending.clear()
        self._arrived.clear()
        self._quiet_since.clear()
        self.last_processed_ms = None
        self.expected = set()
        self._ego.clear()
        self._ego_expected = False
        self.predictor.reset()
        self._event("time_jumped_back", detail)

    def observe_clock(self, clock_ms: int, now_ns: int | None = None) -> list[AssembledFrame]:
        """Note the node's clock; if it jumped back by more than ``time_jump_ms``, clear every history."""
        out: list[AssembledFrame] = []
        high = self._clock_high_ms
        if high is not None and clock_ms < high - self.config.time_jump_ms:
            self._clear(out, f"the clock jumped back from {high} ms to {clock_ms} ms: clearing all histories",
                        time.monotonic_ns() if now_ns is None else now_ns)
            self._clock_high_ms = clock_ms
        else:
            self._clock_high_ms = clock_ms if high is None else max(high, clock_ms)
        return out

    # -- input -----------------------------------------------------------------------------

    def add(self, state: ObjectState, now_ns: int | None = None, clock_ms: int | None = None) -> list[AssembledFrame]:
        """Take one observation; return the frames it completed (oldest first).

        ``now_ns``: wall time (monotonic ns; default now).  ``clock_ms``: the node's clock on the
        stamps' time base (sim or wall), or None if it has none yet.
        """
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        out = self.observe_clock(clock_ms, now_ns) if clock_ms is not None else []
        if now_ns >= self._next_sweep_ns:
            self._forget_silent(now_ns)
        problem = observation_problem(state, self.config, clock_ms)
        if problem is None and self.config.ego_id and state.object_id == self.config.ego_id:
            problem = ("ego_id_in_input", f"an input object has the ego's id {state.object_id!r}: the ego comes "
                       "from its own odometry only, never twice")
        if problem is not None:
            self._reject(*problem)
            return out
        oid = state.object_id
        obj = self.objects.get(oid)
        off_line = self._off_line_reason(state.t_ms, self.latest_ms(), obj)
        if obj is None:
            obj = self.objects[oid] = _Object(oid)
        obj.seen_ns = now_ns
        if off_line is not None:
            self._hold(obj, state, off_line, now_ns, out)
        else:
            self._on_line(obj, state, now_ns, out)
        return out

    def add_ego(self, state: ObjectState, clock_ms: int | None = None,
                now_ns: int | None = None) -> list[AssembledFrame]:
        """Take one observation of the ego vehicle (its own odometry, any rate).

        Checked like any observation (rejections prefixed ``ego_``), kept in a short buffer, and
        joined to every frame the assembler processes, at the frame's stamp (interpolated between
        the two samples around it, or the nearest within ``ego_sync_ms``), so the ego pairs like any
        tracked object; like one, it is waited for (a frame is complete once the ego has a sample at
        or after its stamp, or after ``frame_quiet_ms``).  Returns the frames it completed.  A stamp at
        or before the ego's last is ``ego_out_of_order_stamp``; one more than ``time_jump_ms`` behind
        the last processed frame, ``ego_stale`` (the frames still pending wait for it, however far the
        tracker's topic is ahead).
        """
        problem = (observation_problem(state, self.config, clock_ms)
                   or self._ego.problem(state, self.last_processed_ms, self.config.time_jump_ms))
        if problem is not None:
            self._reject("ego_" + problem[0], problem[1])
            return []
        self._ego.add(state)
        out: list[AssembledFrame] = []
        if self.pending:
            self._process_complete(max(self.pending), out, time.monotonic_ns() if now_ns is None else now_ns)
        return out

    def complete_through(self, stamp_ms: int, now_ns: int | None = None) -> list[AssembledFrame]:
        """Process every pending frame up to ``stamp_ms`` now (an input whose message is a whole frame)."""
        out: list[AssembledFrame] = []
        self._process_up_to(stamp_ms, out, time.monotonic_ns() if now_ns is None else now_ns)
        return out

    # -- on and off the time line ------------------------------------------------------------

    def _off_line_reason(self, t: int, latest: int | None, obj: _Object | None) -> str | None:
        """Why a stamp is off the time line (see the module's docstring), or None if it is on it."""
        if latest is None:
            return None
        jump = self.config.time_jump_ms
        if obj is not None and (t <= obj.last_ms or t > latest):
            for run in obj.runs:
                if run.continued_by(t, jump):
                    return run.reason  # it continues a run off the line (a short loop, a forward seek)
        if t > latest + jump:
            return "stamp_far_ahead"
        if obj is not None and obj.last_ms and t < obj.last_ms - jump:
            return "object_time_jumped_back"
        if t < latest - jump and (obj is None or not obj.last_ms):
            return "stamp_far_behind"
        return None

    def _on_line(self, obj: _Object, state: ObjectState, now_ns: int, out: list[AssembledFrame]) -> None:
        """Place an observation on the time line: into its pending frame, or late into its history."""
        if obj.runs and obj.last_ms and abs(state.t_ms - obj.last_ms) <= self.config.time_jump_ms:
            # it continues its own track on the line: its runs off the line were noise.  (An object
            # never on the line keeps them: one stray stamp on a ghost's line must not undo a real run.)
            self._drop_runs(obj)
        elif obj.runs and not obj.last_ms:
            lead = next((r for r in obj.runs if r.continued_by(state.t_ms, self.config.time_jump_ms)), None)
            if lead is not None:
                # A new object's run that leads onto the line: a track whose first observations came more than
                # time_jump_ms behind it (a node behind its input drains one per-object topic after another, and
                # a new object's last).  Its held observations go in first, in order, as if they had come on it
                # (its history; the frames they missed are gone); its other runs were noise.
                obj.runs.remove(lead)
                self._drop_runs(obj)
                for held in lead.states:
                    self._on_line(obj, held, now_ns, out)
        obj.on_line_ns = now_ns
        t, oid = state.t_ms, state.object_id
        if self.last_processed_ms is not None and t <= self.last_processed_ms:
            # Its frame was processed already: keep the sample in the history if it is news for the
            # object (no prediction at that stamp), else it is a duplicate / out-of-order stamp.
            counts: Counter[str] = Counter()
            if self.predictor.add_frame([state], counts) == 1:
                self.late_added += 1
                obj.last_ms = max(obj.last_ms, t)
                if t == self.last_processed_ms:
                    self.expected.add(oid)  # it belongs to the last processed frame: expect it in the next
            else:
                reason = next(iter(counts))
                self._reject(reason, f"object {oid}: stamp {t} ms")
            return
        frame = self.pending.setdefault(t, {})
        if oid in frame:
            self._reject("duplicate_stamp", f"object {oid}: two observations with stamp {t} ms")
            return
        frame[oid] = state
        obj.last_ms = max(obj.last_ms, t)
        self._arrived[t] = self._quiet_since[t] = now_ns
        self._process_complete(t, out, now_ns)

    def _hold(self, obj: _Object, state: ObjectState, reason: str, now_ns: int, out: list[AssembledFrame]) -> None:
        """Keep an off-line observation for its object; move the time line if the objects jumped together."""
        cfg = self.config
        jump = cfg.time_jump_ms
        run = next((r for r in obj.runs if r.continued_by(state.t_ms, jump)), None)
        if run is None:
            if len(obj.runs) >= _MAX_RUNS:
                # the shortest run (the oldest of equals) was noise: a fuzzer's odd stamp between real ones
                worst = min(range(len(obj.runs)), key=lambda i: (len(obj.runs[i].states), i))
                self._count_dropped(obj.runs.pop(worst))
            run = _Run(reason, now_ns)
            obj.runs.append(run)
        elif len(run.states) >= cfg.max_held:
            run.states.popleft()
            run.order.popleft()
            self._reject(run.reason, f"object {obj.object_id}: more than {cfg.max_held} observations off the "
                         "time line; the oldest dropped")
        obj.held_high_ms = max(obj.held_high_ms, state.t_ms)
        self._arrivals += 1
        run.states.append(state)
        run.order.append((obj.held_high_ms, self._arrivals))
        if len(run.states) < 2:
            return
        self._tracks_off_line.add(obj.object_id)
        confirmed = now_ns - cfg.jump_confirm_ms * 1_000_000
        group = [o for o in self._tracks_off_line
                 if any(len(r.states) >= 2 and r.since_ns <= confirmed and abs(r.states[-1].t_ms - state.t_ms) <= jump
                        for r in self.objects[o].runs)]
        if not group:
            return
        since = min(r.since_ns for o in group for r in self.objects[o].runs)
        on_line = sum(1 for o in self.objects.values() if o.on_line_ns >= since and not o.runs)
        if len(group) > on_line:
            self._move_line(len(group), state.t_ms, out, now_ns)

    def _move_line(self, n_group: int, to_ms: int, out: list[AssembledFrame], now_ns: int) -> None:
        """``n_group`` objects jumped together to ``to_ms``: move the time line there, release their observations.

        Released: every run that ends within ``time_jump_ms`` of ``to_ms`` (the group's tracks, and the
        objects that have jumped with them but sent once so far); the other runs are dropped.
        """
        latest = self.latest_ms()
        jump = self.config.time_jump_ms
        keyed: list[tuple[tuple[int, int], ObjectState]] = []
        for obj in self.objects.values():
            for run in obj.runs:
                if abs(run.states[-1].t_ms - to_ms) <= jump:
                    keyed.extend(zip(run.order, run.states, strict=True))
                else:
                    self._count_dropped(run)
            obj.runs.clear()
            obj.held_high_ms = 0
        self._tracks_off_line.clear()
        released = [st for _, st in sorted(keyed, key=lambda ks: ks[0])]
        if latest is not None and to_ms < latest:
            self._clear(out, f"the tracked objects jumped back together ({n_group} of them, from {latest} ms "
                        f"to {to_ms} ms): clearing all histories", now_ns)
        else:
            self._process_up_to(None, out, now_ns)  # forward: the old frames are complete
            self.expected = set()
            self._event("time_jumped_forward", f"the tracked objects jumped forward together ({n_group} of "
                        f"them, from {latest} ms to {to_ms} ms)")
        for st in released:
            obj = self.objects.setdefault(st.object_id, _Object(st.object_id))
            obj.seen_ns = now_ns
            self._on_line(obj, st, now_ns, out)

    def _count_dropped(self, run: _Run) -> None:
        self.rejected[run.reason] += len(run.states)
        self._report(run.reason, f"{len(run.states)} observation(s) off the time line dropped")

    def _drop_runs(self, obj: _Object) -> None:
        for run in obj.runs:
            self._count_dropped(run)
        obj.runs.clear()
        obj.held_high_ms = 0
        self._tracks_off_line.discard(obj.object_id)

    def _forget_silent(self, now_ns: int) -> None:
        """Forget objects silent for ``forget_after_ms`` (their held observations count as dropped)."""
        cutoff = now_ns - self.config.forget_after_ms * 1_000_000
        for oid in [o for o, v in self.objects.items() if v.seen_ns < cutoff]:
            self._drop_runs(self.objects.pop(oid))
        self._next_sweep_ns = now_ns + 100_000_000

    # -- frames ----------------------------------------------------------------------------

    def _process_complete(self, t_ms: int, out: list[AssembledFrame], now_ns: int) -> None:
        """Process the pending frames that can get no more observations, oldest first.

        With an ego that joined the last frame, a frame also waits for an ego sample at or after its
        stamp (the ego is waited for like any tracked object; ``frame_quiet_ms`` still ends the wait).
        """
        if self.config.single_stream:
            for stamp in sorted(s for s in self.pending if s < t_ms):
                if not self._ego_ready(stamp):
                    return
                self._process(stamp, out, now_ns)
        for stamp in sorted(self.pending):
            expected = self.expected
            if not expected or not self._ego_ready(stamp):
                return
            frame = self.pending[stamp]
            # (the keys view's >= : False at once while the frame holds fewer objects; issubset(frame) copied the
            # frame into a set at every observation, O(objects^2) per frame: ~5 ms at 500 objects)
            if not (frame.keys() >= expected or all(self._reported_through(o) >= stamp for o in expected)):
                return
            self._process(stamp, out, now_ns)

    def _ego_ready(self, stamp: int) -> bool:
        """Whether the ego (if it joined the last frame) has a sample at or after ``stamp``."""
        return not self._ego_expected or self._ego.reaches(stamp)

    def _reported_through(self, oid: str) -> int:
        """The newest stamp object ``oid`` has reported on the time line (0: none)."""
        obj = self.objects.get(oid)
        return obj.last_ms if obj is not None else 0

    def quiet_frames(self, now_ns: int | None = None) -> list[AssembledFrame]:
        """Process every frame up to the newest one without an observation for ``frame_quiet_ms``."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        out: list[AssembledFrame] = []
        quiet_ns = self.config.frame_quiet_ms * 1_000_000
        quiet = [s for s, since in self._quiet_since.items() if now_ns - since >= quiet_ns]
        if quiet:
            newest = max(quiet)
            self._process_up_to(newest, out, now_ns)
            self._process_complete(newest, out, now_ns)
        return out

    def processing_ended(self, now_ns: int | None = None) -> None:
        """No observation could arrive while the caller processed frames: their quiet time starts now."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        for stamp in self._quiet_since:
            self._quiet_since[stamp] = now_ns

    def busy_ended(self, since_ns: int, now_ns: int | None = None) -> None:
        """The caller took no observation of other inputs from ``since_ns`` to now (it drained one topic's queue):
        that time is not quiet for any pending frame (the quiet time before it still counts).

        A node behind its input takes one topic's backlog, then the next's: the frames the first completes but
        for the second's objects (the ego's odometry, a per-object topic) waited through the whole drain, with
        their observations queued, and were called quiet at the drain's end (the ego's pairs of ~8 s of a 4x
        replay lost on a loaded machine).
        """
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        busy = max(0, now_ns - since_ns)
        for stamp, quiet in self._quiet_since.items():  # quiet before the drain counts, during it not
            self._quiet_since[stamp] = quiet + busy if quiet < since_ns else now_ns

    def _process_up_to(self, newest: int | None, out: list[AssembledFrame], now_ns: int) -> None:
        for stamp in sorted(s for s in self.pending if newest is None or s <= newest):
            self._process(stamp, out, now_ns)

    def _process(self, stamp: int, out: list[AssembledFrame], now_ns: int) -> None:
        states = self.pending.pop(stamp, {})
        arrived = self._arrived.pop(stamp, now_ns)
        self._quiet_since.pop(stamp, None)
        if self.last_processed_ms is not None and stamp <= self.last_processed_ms:
            return
        t0 = time.perf_counter()
        result = None
        expected = set(states)  # the ego is joined below: _ego_expected says whether to wait for it
        ego = self._ego.at(stamp) if self._ego else None
        self._ego_expected = ego is not None
        if ego is not None:
            states = {**states, ego.object_id: ego}
        try:
            result = self.predictor.step(stamp, list(states.values()))
            for reason, n in result.rejected.items():
                self._reject(reason, f"{n} observation(s) at stamp {stamp} ms")
        except Exception as exc:  # noqa: BLE001 - a bug must cost one frame, not the stream
            self._reject("internal_error", f"frame {stamp} ms: {type(exc).__name__}: {exc}")
        self.expected = expected
        self.last_processed_ms = stamp
        out.append(AssembledFrame(stamp, states, result, arrived, (time.perf_counter() - t0) * 1000.0))

    @property
    def tracked_objects(self) -> int:
        """Objects with a history in the predictor."""
        return len(self.predictor.tracks)

    def held_observations(self) -> int:
        """Observations held off the time line right now."""
        return sum(len(r.states) for o in self.objects.values() for r in o.runs)

    # -- counts --------------------------------------------------------------------------------

    def _reject(self, reason: str, detail: str) -> None:
        self.rejected[reason] += 1
        self._report(reason, detail)

    def _event(self, name: str, detail: str) -> None:
        self.events[name] += 1
        self._report_event(name, detail)
