"""The frame assembler: frames from single observations, and the one time-line rule (no ROS, milliseconds)."""

from __future__ import annotations

import math
import random

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from test_predictor import make_predictor

from cpt_predictor.online.frame_assembler import AssemblerConfig, FrameAssembler
from cpt_predictor.online.predictor import ObjectState

MS = 1_000_000  # ns


def pair_states(k: int, t0: int = 10_000, ids: tuple[str, str] = ("T", "I")) -> list[ObjectState]:
    """Frame k of a target on the x axis (15 m, 10 m/s) and an interacting vehicle on the y axis (8 m/s)."""
    t = t0 + 100 * k
    return [ObjectState(ids[0], t, 15.0 + 1.0 * k, 0.0, 0.0, 10.0),
            ObjectState(ids[1], t, 0.0, 0.8 * k, np.pi / 2, 8.0)]


class Clock:
    """Wall time that advances 1 ms per call (the assembler's quiet and jump rules run on it)."""

    def __init__(self) -> None:
        self.ns = 1_000 * MS

    def __call__(self, step_ms: int = 1) -> int:
        self.ns += step_ms * MS
        return self.ns


def assembler(**cfg) -> tuple[FrameAssembler, list[tuple[str, str]]]:
    """An assembler and the list of its reports: rejections and time-line events, in order."""
    reports: list[tuple[str, str]] = []
    a = FrameAssembler(make_predictor(), AssemblerConfig(**cfg), lambda r, d: reports.append((r, d)),
                       lambda e, d: reports.append((e, d)))
    return a, reports


def pairs_by_stamp(frames) -> dict[int, list[tuple[str, str, str]]]:
    """{stamp: [(zone, target, interacting), ...]} of the frames that had pairs."""
    out = {}
    for f in frames:
        if f.result is not None and f.result.keys:
            out[f.stamp_ms] = [(k.zone_id, k.target_id, k.interacting_id) for k in f.result.keys]
    return out


def windows_by_stamp(frames) -> dict[int, np.ndarray]:
    return {f.stamp_ms: np.concatenate([f.result.windows.s_T, f.result.windows.v_I], axis=1)
            for f in frames if f.result is not None and f.result.windows is not None}


def feed(a: FrameAssembler, states, clock: Clock, clock_ms=None) -> list:
    """Add ``states`` 1 ms apart, then let the rest of a 100 ms frame period pass (quiet frames flushed)."""
    out = []
    for s in states:
        out += a.add(s, clock(), clock_ms)
    return out + a.quiet_frames(clock(max(40, 100 - len(states))))


def test_a_later_stamp_completes_a_frame_on_one_stream_and_the_pair_is_predicted_once_the_window_is_full():
    a, reports = assembler()
    clock = Clock()
    frames = []
    for k in range(15):
        frames += feed(a, pair_states(k), clock)
    # the first by the second's stamp, the others as soon as both objects of the frame before are in
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(15)]
    assert sorted(pairs_by_stamp(frames)) == [10_000 + 100 * k for k in range(9, 15)]
    assert not a.rejected and not reports


def test_per_object_topics_complete_a_frame_once_every_object_reported_and_quiet_frames_flush():
    a, _ = assembler(single_stream=False, frame_quiet_ms=50)
    clock = Clock()
    t, i = pair_states(0)
    assert a.add(t, clock()) == [] and a.add(i, clock()) == []  # nothing expected yet: only the quiet rule
    assert a.quiet_frames(clock(20)) == []
    assert [f.stamp_ms for f in a.quiet_frames(clock(40))] == [10_000]
    t, i = pair_states(1)
    assert a.add(t, clock()) == []
    assert [f.stamp_ms for f in a.add(i, clock())] == [10_100]  # both expected objects are in


def test_a_sample_after_its_frame_was_processed_is_added_to_the_history():
    a, _ = assembler(single_stream=False, frame_quiet_ms=50)
    clock = Clock()
    feed(a, pair_states(0), clock)
    a.quiet_frames(clock(100))
    t, i = pair_states(1)
    feed(a, [t], clock)
    a.quiet_frames(clock(100))  # I is silent: the frame goes without it
    assert a.add(i, clock()) == [] and a.late_added == 1
    assert list(a.predictor.tracks["I"].times) == [10_000, 10_100]


def test_bad_values_are_rejected_by_reason():
    a, reports = assembler(map_box=(-100.0, -100.0, 100.0, 100.0), max_object_id_len=8)
    clock = Clock()
    feed(a, pair_states(0), clock)
    bad = [
        ObjectState("", 10_100, 1.0, 1.0, 0.0),
        ObjectState("x" * 9, 10_100, 1.0, 1.0, 0.0),
        ObjectState("z", 0, 1.0, 1.0, 0.0),
        ObjectState("f", 10_100, 1.0, 1.0, 0.0, frame_id="odom"),
        ObjectState("n", 10_100, math.nan, 1.0, 0.0),
        ObjectState("s", 10_100, 1.0, 1.0, 0.0, math.inf),
        ObjectState("o", 10_100, 500.0, 1.0, 0.0),
    ]
    feed(a, bad, clock)
    feed(a, [pair_states(1)[0]] * 2, clock)
    assert dict(a.rejected) == {"missing_object_id": 1, "object_id_too_long": 1, "zero_stamp": 1,
                                "wrong_frame_id": 1, "non_finite_pose": 1, "non_finite_speed": 1, "off_map": 1,
                                "duplicate_stamp": 1}
    assert len(reports) == 8


def test_stamps_ahead_of_the_clock_are_rejected():
    a, _ = assembler(max_stamp_ahead_ms=500)
    clock = Clock()
    feed(a, pair_states(0), clock, clock_ms=10_000)
    feed(a, [ObjectState("T", 10_600, 16.0, 0.0, 0.0, 10.0)], clock, clock_ms=10_050)
    assert a.rejected == {"stamp_ahead_of_clock": 1}


def test_the_clock_jumping_back_clears_every_history_once():
    a, _ = assembler()
    clock = Clock()
    for k in range(12):
        feed(a, pair_states(k), clock, clock_ms=10_000 + 100 * k)
    frames = []
    for k in range(12):
        frames += feed(a, pair_states(k), clock, clock_ms=10_000 + 100 * k)  # the bag looped, /clock with it
    assert a.events == {"time_jumped_back": 1} and not a.rejected and a.predictor.resets == 1
    assert sorted(pairs_by_stamp(frames)) == [10_000 + 100 * k for k in range(9, 12)]


def test_the_objects_jumping_back_together_clear_once_and_lose_no_frame():
    a, _ = assembler()
    clock = Clock()
    for k in range(30):
        feed(a, pair_states(k), clock)
    frames = []
    for k in range(14):
        frames += feed(a, pair_states(k), clock)  # a looped bag without /clock
    assert a.events == {"time_jumped_back": 1} and not a.rejected and a.predictor.resets == 1
    # the two frames held while the jump was not yet certain are released: every frame is there
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(14)]
    assert sorted(pairs_by_stamp(frames)) == [10_000 + 100 * k for k in range(9, 14)]


def test_the_objects_jumping_forward_together_move_the_line_without_a_reset():
    a, reports = assembler()
    clock = Clock()
    frames = []
    for k in range(12):
        frames += feed(a, pair_states(k), clock)
    for k in range(12, 30):
        frames += feed(a, pair_states(k, t0=20_000), clock)  # 10 s later
    assert a.predictor.resets == 0 and not a.rejected and a.events == {"time_jumped_forward": 1}
    assert ("time_jumped_forward" in {r for r, _ in reports})
    later = [s for s in pairs_by_stamp(frames) if s > 20_000]
    assert later == [20_000 + 100 * k for k in range(12 + 9, 30)]  # a fresh window, nothing lost


def test_one_object_whose_clock_goes_back_is_its_own_problem():
    a, _ = assembler()
    clock = Clock()
    frames = []
    for k in range(25):
        frames += feed(a, pair_states(k), clock)
        if k >= 12:  # a third object, whose stamps went 60 s back, in order
            frames += feed(a, [ObjectState("G", 10_000 + 100 * k - 60_000 + 100_000, 16.0, 5.0, 0.0, 1.0)], clock)
            frames += feed(a, [ObjectState("H", -50_000 + 100 * k + 100_000, 30.0, 0.0, 0.0, 1.0)], clock)
    assert a.predictor.resets == 0
    assert sorted(pairs_by_stamp(frames)) == [10_000 + 100 * k for k in range(9, 25)]


def _hostile(rng: random.Random, t: int, real_ids: list[str]) -> ObjectState:
    """One observation of the fuzzer: odd stamps, ids and values (an INTERACTION-like replay's neighbour)."""
    kind = rng.randrange(8)
    ghost = rng.choice(["ghost" + str(rng.randrange(10**6)), "\u00e9\u4e2d" * rng.randrange(1, 5), "x" * 2000])
    # a real id with odd stamps or values; a plausible message on the line (kind 7) can only be a stranger
    oid = ghost if kind == 7 or rng.random() < 0.5 else rng.choice(real_ids)
    stamp = t
    x, y, h, v, frame = 15.0, 0.0, 0.0, 5.0, "map"
    if kind == 0:
        stamp = t + rng.randrange(10**7, 10**12)  # 10^4 .. 10^9 s ahead
    elif kind == 1:
        stamp = t - rng.randrange(30_000, 3_600_000)  # 30 .. 3600 s behind
    elif kind == 2:
        stamp = 0
    elif kind == 3:
        x = rng.choice([math.nan, math.inf, -math.inf])
    elif kind == 4:
        v = math.inf
    elif kind == 5:
        frame = "odom"
    elif kind == 6:
        x = 1e7
    # kind 7: a plausible stranger on the line (it becomes an object of its own)
    return ObjectState(oid, stamp, x, y, h, v, frame)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), use_clock=st.booleans(), single_stream=st.booleans())
def test_a_flood_of_hostile_observations_leaves_every_real_prediction_intact(seed, use_clock, single_stream):
    """About 900 hostile observations a second around a 10 Hz pair (the clock-fuzzing case of the fault table)."""
    rng = random.Random(seed)
    clean, _ = assembler(map_box=(-100.0, -100.0, 100.0, 100.0), single_stream=single_stream, frame_quiet_ms=30)
    fuzzed, _ = assembler(map_box=(-100.0, -100.0, 100.0, 100.0), single_stream=single_stream, frame_quiet_ms=30)
    c1, c2 = Clock(), Clock()
    want, got = [], []
    t0 = 4_000_000  # an hour into the recording: stamps 30-3600 s behind are valid stamps
    for k in range(40):
        t = t0 + 100 * k
        clock_ms = t if use_clock else None
        want += feed(clean, pair_states(k, t0), c1, clock_ms)
        hostile = [_hostile(rng, t, ["T", "I"]) for _ in range(90)]
        mixed = pair_states(k, t0) + hostile
        rng.shuffle(mixed)
        got += feed(fuzzed, mixed, c2, clock_ms)
    real = {"T", "I"}

    def real_pairs(frames):
        return {s: [p for p in ps if {p[1], p[2]} <= real] for s, ps in pairs_by_stamp(frames).items()}

    assert {s: p for s, p in real_pairs(got).items() if p} == real_pairs(want)
    # every frame of the pair was processed, in order (a ghost that came first may have cost one reset)
    real_stamps = [f.stamp_ms for f in want]
    assert [f.stamp_ms for f in got if f.stamp_ms in set(real_stamps)] == real_stamps
    assert fuzzed.predictor.resets <= 1
    w, g = windows_by_stamp(want), windows_by_stamp(got)
    for stamp, rows in w.items():
        keys = [(k.target_id, k.interacting_id) for f in got if f.stamp_ms == stamp for k in f.result.keys]
        np.testing.assert_array_equal(g[stamp][keys.index(("T", "I"))], rows[0])


def test_a_ghost_that_came_first_cannot_hold_the_line():
    a, _ = assembler()
    clock = Clock()
    frames = feed(a, [ObjectState("ghost", 10**9, 1.0, 1.0, 0.0)], clock)
    for k in range(14):
        frames += feed(a, pair_states(k), clock)
    assert sorted(pairs_by_stamp(frames)) == [10_000 + 100 * k for k in range(9, 14)]
    assert a.events == {"time_jumped_back": 1} and not a.rejected


def _ego_states(k_from: int, k_to: int, every_ms: int = 20, offset_ms: int = 7):
    """The interacting vehicle of pair_states as the ego: its own 50 Hz odometry, stamps off the frames'."""
    out = []
    for t in range(10_000 + 100 * k_from + offset_ms, 10_000 + 100 * k_to, every_ms):
        k = (t - 10_000) / 100
        out.append(ObjectState("ego", t, 0.0, 0.8 * k, np.pi / 2, 8.0))
    return out


def test_the_ego_joins_every_frame_at_its_stamp_and_is_never_waited_for():
    a, _ = assembler(ego_id="ego")
    ref, _ = assembler()
    clock = Clock()
    frames, want = [], []
    ego = _ego_states(0, 16)
    for k in range(15):
        for sample in [e for e in ego if e.t_ms <= 10_000 + 100 * k + 50]:
            a.add_ego(sample)
        ego = [e for e in ego if e.t_ms > 10_000 + 100 * k + 50]
        frames += feed(a, pair_states(k)[:1], clock)  # the tracker reports only the target
        want += feed(ref, [pair_states(k)[0], ObjectState("ego", 10_000 + 100 * k, 0.0, 0.8 * k, np.pi / 2, 8.0)],
                     clock)
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(15)]
    assert all("ego" in f.states for f in frames)
    assert pairs_by_stamp(frames) == {s: [("z", "T", "ego")] for s in range(10_900, 11_500, 100)}
    got, exp = windows_by_stamp(frames), windows_by_stamp(want)
    for s in exp:
        np.testing.assert_allclose(got[s], exp[s], atol=1e-9)  # interpolated = the track at the stamp


def test_a_stale_or_bad_ego_is_rejected_and_counted_and_the_others_go_on():
    a, _ = assembler(ego_id="ego")
    clock = Clock()
    frames = []
    for k in range(12):
        frames += feed(a, pair_states(k), clock)
    a.add_ego(ObjectState("ego", 11_100, math.nan, 0.0, 0.0, 1.0))
    a.add_ego(ObjectState("ego", 11_100, 1.0, 0.0, 0.0, 1.0))
    a.add_ego(ObjectState("ego", 11_050, 1.0, 0.0, 0.0, 1.0))
    a.add_ego(ObjectState("ego", 5_000, 1.0, 0.0, 0.0, 1.0))
    feed(a, [ObjectState("ego", 11_200, 1.0, 0.0, 0.0, 1.0)], clock)  # the tracker must not report the ego
    for k in range(12, 15):
        frames += feed(a, pair_states(k), clock)
    assert a.rejected == {"ego_non_finite_pose": 1, "ego_out_of_order_stamp": 1, "ego_stale": 1,
                          "ego_id_in_input": 1}
    assert sorted(pairs_by_stamp(frames)) == [10_000 + 100 * k for k in range(9, 15)]


def test_the_ego_drained_after_two_seconds_of_the_trackers_frames_completes_them_exactly():
    """A node behind its input drains one topic's queue, then the other's: the tracker's frames run up to
    2 s ahead of the ego's samples (in order, not stale).  The frames wait and the samples complete them."""
    a, _ = assembler(ego_id="ego", frame_quiet_ms=10_000)
    ref, _ = assembler(frame_quiet_ms=10_000)
    clock = Clock()
    ego = _ego_states(0, 27)
    frames, want = [], []
    for k in range(5):  # in step
        frames += [f for e in ego if 10_000 + 100 * (k - 1) + 50 < e.t_ms <= 10_000 + 100 * k + 50
                   for f in a.add_ego(e, now_ns=clock())]
        frames += a.add(pair_states(k)[0], clock())
    for k in range(5, 26):  # the tracker's queue first ...
        frames += a.add(pair_states(k)[0], clock())
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(5)]
    for e in ego:  # ... then the ego's
        if e.t_ms > 10_000 + 100 * 4 + 50:
            frames += a.add_ego(e, now_ns=clock())
    for k in range(26):
        want += ref.add(pair_states(k)[0], clock()) + ref.add(
            ObjectState("ego", 10_000 + 100 * k, 0.0, 0.8 * k, np.pi / 2, 8.0), clock())
    assert not a.rejected
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(26)]
    assert all("ego" in f.states for f in frames)
    got, exp = windows_by_stamp(frames), windows_by_stamp(want)
    assert sorted(got) == list(range(10_900, 12_600, 100)) and set(exp) <= set(got)
    for s in exp:
        np.testing.assert_allclose(got[s], exp[s], atol=1e-9)  # interpolated at each stamp, not the nearest


def test_a_drain_of_one_topic_is_no_quiet_time_for_the_frames_waiting_on_another():
    """The tracker's backlog drained over 2 s of wall time (the node behind its input), the ego's next: the
    frames waiting for the ego are not quiet at the drain's end (they were, and went out without the ego)."""
    a, _ = assembler(ego_id="ego", frame_quiet_ms=300)
    clock = Clock()
    ego = _ego_states(0, 27)
    frames = []
    for k in range(5):  # in step
        frames += [f for e in ego if 10_000 + 100 * (k - 1) + 50 < e.t_ms <= 10_000 + 100 * k + 50
                   for f in a.add_ego(e, now_ns=clock())]
        frames += a.add(pair_states(k)[0], clock())
    drain_start = clock()
    for k in range(5, 26):  # the tracker's queue: 21 frames in 2 s of wall time
        frames += a.add(pair_states(k)[0], clock(95))
    a.busy_ended(drain_start, clock())
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(5)]
    assert a.quiet_frames(clock(10)) == []  # 100 ms of quiet before the drain at most, not 300
    for e in ego:  # ... then the ego's queue
        if e.t_ms > 10_000 + 100 * 4 + 50:
            frames += a.add_ego(e, now_ns=clock())
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(26)]
    assert all("ego" in f.states for f in frames) and not a.rejected
    # the quiet time before a drain still counts: a frame silent for 250 ms, then a 1 s drain, then 60 ms
    b, _ = assembler(frame_quiet_ms=300)
    b.add(pair_states(0)[0], clock())
    t_busy = clock(250)
    b.busy_ended(t_busy, clock(1000))
    assert b.quiet_frames(clock(40)) == [] and [f.stamp_ms for f in b.quiet_frames(clock(20))] == [10_000]


def test_a_new_objects_topic_drained_after_two_seconds_of_the_others_goes_into_its_history():
    """Per-object topics, the node behind its input: T's and I's queues drained first (2 s of stamps), then the
    queue of N, new from frame 10: its observations came up to 1.5 s behind the line, and are its history (the
    first 5 were held as ``stamp_far_behind`` and dropped, a gap in its history; after 5 s of lag, more than
    ``max_held`` = 50: "observations off the time line")."""
    a, _ = assembler(single_stream=False, frame_quiet_ms=50)
    clock = Clock()
    frames = []
    for k in range(5):  # in step (the first frame: by the quiet rule)
        frames += feed(a, pair_states(k), clock)
    for i in (0, 1):  # T's queue, then I's
        frames += [f for k in range(5, 26) for f in a.add(pair_states(k)[i], clock())]
    assert [f.stamp_ms for f in frames] == [10_000 + 100 * k for k in range(26)]  # each once T and I reported
    new = [ObjectState("N", 10_000 + 100 * k, 60.0, 0.5 * k, 0.0, 5.0) for k in range(10, 26)]
    for obs in new:  # N's queue
        frames += a.add(obs, clock())
    assert not a.rejected and a.held_observations() == 0
    assert a.late_added == 16  # into its history (the frames they missed are gone)
    assert a.predictor.tracks["N"].regular_run == 16  # a whole history: its pairs get full windows


def test_a_frame_waits_for_the_ego_like_for_any_tracked_object():
    a, _ = assembler(ego_id="ego")
    clock = Clock()
    ego = {k: ObjectState("ego", 10_000 + 100 * k, 0.0, 0.8 * k, np.pi / 2, 8.0) for k in range(5)}
    a.add_ego(ego[0])
    assert a.add(pair_states(0)[0], clock()) == []
    assert [f.stamp_ms for f in a.quiet_frames(clock(60))] == [10_000]  # the first frame: by the quiet rule
    frames = a.add(pair_states(1)[0], clock())  # the target of frame 1 is in, the ego of frame 1 is not yet
    assert frames == [] and list(a.pending) == [10_100]
    frames = a.add_ego(ego[1])
    assert [f.stamp_ms for f in frames] == [10_100] and frames[0].states["ego"] == ego[1]
