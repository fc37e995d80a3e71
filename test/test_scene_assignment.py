from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.scene.assignment import (
    AssignmentParams,
    PathTracker,
    assign_along_track,
    hysteresis,
    path_membership,
)
from cpt_predictor.scene.reference_path import ReferencePath

EAST = ReferencePath([[-50.0, 0.0], [50.0, 0.0]], s_origin=50.0)  # along +x, conflict point at the origin
NORTH = ReferencePath([[0.0, -50.0], [0.0, 50.0]], s_origin=50.0)  # along +y, crossing it at the origin


def test_membership_needs_position_and_heading():
    xy = np.array([[10.0, 1.0], [10.0, 1.0], [10.0, -2.0], [10.0, 0.5], [-60.0, 0.0], [10.0, 40.0]])
    heading = np.array([0.0, math.pi, 0.0, math.radians(50), 0.0, 0.0])
    on, s, d = path_membership(EAST, xy, heading, lateral_tol=1.75, heading_tol=math.radians(45))
    # aligned & close / wrong way / too far laterally / heading off by 50 deg / 10 m before the start / far away
    np.testing.assert_array_equal(on, [True, False, False, False, False, False])
    np.testing.assert_allclose(s[:5], [10, 10, 10, 10, -60])
    np.testing.assert_allclose(d[:4], [1.0, 1.0, -2.0, 0.5])
    assert np.isnan(s[5]) and np.isnan(d[5])  # beyond the search radius


def test_heading_resolves_ambiguity_where_paths_cross():
    # (0.5, 0.5) is within tolerance of both paths; the heading says which one the vehicle drives
    xy = np.array([[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]])
    heading = np.array([0.0, math.pi / 2, math.pi / 4 + 0.01])
    on_e, _, _ = path_membership(EAST, xy, heading)
    on_n, _, _ = path_membership(NORTH, xy, heading)
    np.testing.assert_array_equal(on_e, [True, False, False])
    np.testing.assert_array_equal(on_n, [False, True, True])


def test_membership_is_vectorized_over_leading_axes():
    xy = np.zeros((2, 3, 2))
    xy[..., 0] = np.arange(6).reshape(2, 3)
    on, s, d = path_membership(EAST, xy, np.zeros((2, 3)))
    assert on.shape == s.shape == d.shape == (2, 3)
    assert on.all()


def drift(d_values: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """A vehicle moving east along EAST with the given lateral offsets, one sample per metre."""
    n = len(d_values)
    return np.column_stack([np.arange(n, dtype=float), d_values]), np.zeros(n)


def test_hysteresis_keeps_the_path_between_the_tolerances():
    # enter at |d| <= 1.75, leave only beyond 1.75 * 1.5 = 2.625
    d = [2.0, 1.5, 2.0, 2.5, 3.0, 2.0, 2.5, 1.0, 0.0]
    xy, h = drift(d)
    on, s, dd = assign_along_track(EAST, xy, h)
    np.testing.assert_array_equal(on, [False, True, True, True, False, False, False, True, True])
    np.testing.assert_allclose(dd, d)
    # stateless: only the entry tolerances
    on0, _, _ = path_membership(EAST, xy, h)
    np.testing.assert_array_equal(on0, [False, True, False, False, False, False, False, True, True])


def test_hysteresis_on_heading_and_explicit_exit_tolerances():
    xy = np.column_stack([np.arange(5.0), np.zeros(5)])
    h = np.radians([0, 50, 60, 80, 30])
    on, _, _ = assign_along_track(EAST, xy, h)  # exit heading tolerance 67.5 deg
    np.testing.assert_array_equal(on, [True, True, True, False, True])
    p = AssignmentParams(heading_tol=math.radians(45), heading_tol_exit=math.radians(55))
    on, _, _ = assign_along_track(EAST, xy, h, p)
    np.testing.assert_array_equal(on, [True, True, False, False, True])
    with pytest.raises(ValueError, match="lateral_tol_exit .* must be >= lateral_tol"):
        AssignmentParams(lateral_tol=2.0, lateral_tol_exit=1.0)
    with pytest.raises(ValueError, match="heading_tol must be a number >= 0"):
        AssignmentParams(heading_tol=float("nan"))


def test_hysteresis_function_initial_state():
    enter = np.array([False, False, True, False, False])
    stay = np.array([True, False, True, True, False])
    np.testing.assert_array_equal(hysteresis(enter, stay), [False, False, True, True, False])
    np.testing.assert_array_equal(hysteresis(enter, stay, initial=True), [True, False, True, True, False])


def test_nan_samples_are_off_and_break_nothing():
    xy, h = drift([0.0, 0.0, 0.0, 0.0])
    xy[1] = np.nan
    h[2] = np.nan
    on, s, d = assign_along_track(EAST, xy, h)
    np.testing.assert_array_equal(on, [True, False, False, True])
    assert np.isnan(s[1]) and np.isfinite(s[2])


def test_bad_shapes():
    with pytest.raises(ValueError, match=r"need xy \(n, 2\) and heading \(n,\)"):
        assign_along_track(EAST, np.zeros((3, 2)), np.zeros(4))


ARC = ReferencePath(np.c_[20 * np.cos(np.linspace(-1.5, 1.5, 80)), 20 * np.sin(np.linspace(-1.5, 1.5, 80))],
                    s_origin=30.0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 60))
def test_online_tracker_equals_time_series(seed, n):
    rng = np.random.default_rng(seed)
    # a random walk around the arc, with heading noise large enough to flip the assignment
    th = -1.6 + np.cumsum(rng.uniform(0.0, 0.08, n))
    r = 20 + np.cumsum(rng.normal(0, 0.8, n))
    xy = np.c_[r * np.cos(th), r * np.sin(th)]
    heading = th + np.pi / 2 + rng.normal(0, 0.6, n)
    if n > 3:
        xy[rng.integers(0, n)] = np.nan
    params = AssignmentParams(lateral_tol=2.0)
    on, s, d = assign_along_track(ARC, xy, heading, params)
    tracker = PathTracker(ARC, params)
    got = [tracker.update(x, y, hh) for (x, y), hh in zip(xy, heading, strict=True)]
    np.testing.assert_array_equal(on, [g[0] for g in got])
    np.testing.assert_array_equal(s, [g[1] for g in got])
    np.testing.assert_array_equal(d, [g[2] for g in got])


def test_tracker_reset_and_overrides():
    t = PathTracker(EAST, lateral_tol=1.0)
    assert t.update(0.0, 0.9, 0.0)[0]
    assert t.update(1.0, 1.4, 0.0)[0]  # within the exit tolerance 1.5
    t.reset()
    assert not t.update(2.0, 1.4, 0.0)[0]


def test_assignment_speed():
    # ~1M samples per second and path in batches (generous bound on a shared machine)
    # CPU time of this process, not wall time: other work on the machine does not count against it
    rng = np.random.default_rng(0)
    xy = rng.uniform(-25, 25, (200_000, 2))
    h = rng.uniform(-np.pi, np.pi, 200_000)
    assign_along_track(ARC, xy[:10], h[:10])
    t0 = time.process_time()
    assign_along_track(ARC, xy, h)
    assert time.process_time() - t0 < 2.0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), lengths=st.lists(st.integers(1, 25), min_size=1, max_size=6))
def test_many_tracks_in_one_call_equal_one_call_per_track(seed, lengths):
    from cpt_predictor.scene.assignment import assign_along_tracks

    rng = np.random.default_rng(seed)
    n = sum(lengths)
    th = -1.6 + np.cumsum(rng.uniform(0.0, 0.1, n))
    r = 20 + rng.normal(0, 2.0, n)
    xy = np.c_[r * np.cos(th), r * np.sin(th)]
    heading = th + np.pi / 2 + rng.normal(0, 0.5, n)
    starts = np.cumsum([0] + lengths[:-1])
    on, s, d = assign_along_tracks(ARC, xy, heading, starts)
    for a, b in zip(starts, list(starts[1:]) + [n], strict=True):
        on1, s1, d1 = assign_along_track(ARC, xy[a:b], heading[a:b])
        np.testing.assert_array_equal(on[a:b], on1)
        np.testing.assert_array_equal(s[a:b], s1)
    with pytest.raises(ValueError, match="starts must be increasing"):
        assign_along_tracks(ARC, xy, heading, [0, 0])
