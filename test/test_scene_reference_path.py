from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.scene.reference_path import ReferencePath, ReferencePathError


def straight(s_origin: float = 10.0) -> ReferencePath:
    # along +x from (0, 0) to (20, 0), conflict point at x = 10
    return ReferencePath([[0.0, 0.0], [20.0, 0.0]], s_origin=s_origin, name="straight")


def arc(radius: float = 20.0, s_origin: float = 0.0, n: int = 400) -> ReferencePath:
    # counter-clockwise quarter circle from angle -pi/2 (0, -R) to 0 (R, 0), centre at the origin
    th = np.linspace(-np.pi / 2, 0.0, n)
    return ReferencePath(np.c_[radius * np.cos(th), radius * np.sin(th)], s_origin=s_origin, name="arc")


def test_straight_on_and_off_path_signs():
    p = straight()
    s, d = p.frenet([[10.0, 0.0], [15.0, 2.0], [5.0, -3.0]])
    np.testing.assert_allclose(s, [0.0, 5.0, -5.0], atol=1e-12)
    np.testing.assert_allclose(d, [0.0, 2.0, -3.0], atol=1e-12)  # left (+y) positive for a path along +x


def test_straight_before_start_and_past_end_are_not_clamped():
    p = straight()
    s, d = p.frenet([[-7.0, 1.0], [31.0, -2.0]])
    np.testing.assert_allclose(s, [-17.0, 21.0])
    np.testing.assert_allclose(d, [1.0, -2.0])


def test_arc_projection_matches_polar_coordinates():
    R = 20.0
    p = arc(R, s_origin=R * math.pi / 4)  # conflict point at the middle of the arc (angle -pi/4)
    rng = np.random.default_rng(1)
    th = rng.uniform(-np.pi / 2 + 0.05, -0.05, 200)
    r = R + rng.uniform(-3.0, 3.0, 200)
    s, d = p.frenet(np.c_[r * np.cos(th), r * np.sin(th)])
    # the left of a counter-clockwise circle is the inside: d = R - r
    np.testing.assert_allclose(d, R - r, atol=2e-3)
    np.testing.assert_allclose(s, R * (th + np.pi / 2) - R * math.pi / 4, atol=1e-2)  # chord vs arc


def test_arc_extrapolates_along_the_end_tangents():
    R = 20.0
    p = arc(R, s_origin=0.0)
    # before the start (0, -R) the start tangent is +x: a point at x = -5 on that tangent has s = -5
    s, d = p.frenet([[-5.0, -R], [R, 7.0]])
    assert s[0] == pytest.approx(-5.0, abs=1e-3)
    assert d[0] == pytest.approx(0.0, abs=1e-2)
    # past the end (R, 0) the tangent is +y: 7 m beyond the end
    assert s[1] == pytest.approx(p.length + 7.0, abs=1e-2)
    assert p.length == pytest.approx(R * math.pi / 2, rel=1e-4)


def test_vectorized_over_leading_axes_and_nan():
    p = straight()
    pts = np.zeros((3, 4, 2))
    pts[..., 0] = np.arange(12).reshape(3, 4)
    pts[1, 2] = np.nan
    s, d = p.frenet(pts)
    assert s.shape == (3, 4) and d.shape == (3, 4)
    assert np.isnan(s[1, 2]) and np.isnan(d[1, 2])
    np.testing.assert_allclose(s[0], np.arange(4) - 10.0)


def test_point_heading_and_cartesian_inverse():
    R = 20.0
    p = arc(R, s_origin=5.0)
    s = np.array([-8.0, 0.0, 10.0, p.s_end + 3.0])
    xy = p.point_at(s)
    s2, d2 = p.frenet(xy)
    np.testing.assert_allclose(s2, s, atol=1e-9)
    np.testing.assert_allclose(d2, 0.0, atol=1e-9)
    xy_left = p.cartesian(s, 1.5)
    s3, d3 = p.frenet(xy_left)
    np.testing.assert_allclose(s3, s, atol=1e-2)
    np.testing.assert_allclose(d3, 1.5, atol=1e-6)
    # heading of a ccw circle at angle th is th + pi/2; at the start (th = -pi/2) it is 0
    assert p.heading_at(-5.0) == pytest.approx(0.0, abs=1e-2)
    th = (p.s_origin + 10.0) / R - np.pi / 2
    assert p.heading_at(10.0) == pytest.approx(th + np.pi / 2, abs=1e-3)


def test_duplicates_removed_and_errors():
    p = ReferencePath([[0, 0], [0, 0], [1, 0], [1, 0], [3, 0]], max_spacing=10.0)
    np.testing.assert_allclose(p.xy, [[0, 0], [1, 0], [3, 0]])
    np.testing.assert_allclose(p.arclength, [0, 1, 3])
    with pytest.raises(ReferencePathError, match="at least 2 distinct points"):
        ReferencePath([[1, 1], [1, 1]], name="x")
    with pytest.raises(ReferencePathError, match=r"shape \(n, 2\)"):
        ReferencePath([1, 2, 3])
    with pytest.raises(ReferencePathError, match="point 1 is not finite"):
        ReferencePath([[0, 0], [np.nan, 1], [2, 2]])


def test_densified_geometry_unchanged_and_immutable():
    p = ReferencePath([[0, 0], [10, 0], [10, 5]], max_spacing=0.5)
    assert np.max(np.diff(p.arclength)) <= 0.5 + 1e-12
    assert p.length == pytest.approx(15.0)
    with pytest.raises(AttributeError):
        p.s_origin = 3.0
    with pytest.raises(ValueError):
        p.xy[0, 0] = 1.0


@settings(max_examples=60, deadline=None)
@given(
    s=st.floats(-30.0, 50.0),
    d=st.floats(-4.0, 4.0),
)
def test_polyline_roundtrip_property(s, d):
    # an L-shaped path: points off it at (s, d) on its own segments come back (away from the corner)
    p = ReferencePath([[0, 0], [20, 0], [20, 20]], s_origin=10.0)
    if abs(s - 10.0) < abs(d) + 0.1:  # near the corner the nearest segment may be the other leg
        return
    xy = p.cartesian(s, d)
    s2, d2 = p.frenet(xy)
    assert s2 == pytest.approx(s, abs=1e-6)
    assert d2 == pytest.approx(d, abs=1e-6)


def test_projection_speed_batches():
    # about 1M points per second in batches (shared CPU: generous bound)
    # CPU time of this process, not wall time: other work on the machine does not count against it
    th = np.linspace(-np.pi / 2, np.pi, 60)
    p = ReferencePath(np.c_[25 * np.cos(th), 25 * np.sin(th)])
    pts = np.random.default_rng(0).uniform(-40, 40, (200_000, 2))
    p.frenet(pts[:10])
    t0 = time.process_time()
    p.frenet(pts)
    assert time.process_time() - t0 < 2.0
