"""The constant-speed paths of all objects at once are, to the bit, each path's own projection and points."""

from __future__ import annotations

import numpy as np
import pytest

from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.online.object_paths import ON_PATH_HEADING_RAD, ON_PATH_M, constant_speed_paths
from cpt_predictor.scene.reference_path import ReferencePath


def per_path_reference(states, paths, times):
    """The paths one reference path at a time (ReferencePath.project / point_at): what the table must equal."""
    n, k = len(states), len(times)
    xy, heading = np.empty((n, k, 2)), np.empty((n, k))
    pos = np.array([[s.x, s.y] for s in states], dtype=float)
    yaw = np.array([s.heading for s in states], dtype=float)
    speed = np.array([s.speed if np.isfinite(s.speed) else 0.0 for s in states], dtype=float)
    dist = speed[:, None] * np.asarray(times, dtype=float)[None, :]
    best, best_d, best_s = np.full(n, -1), np.full(n, np.inf), np.zeros(n)
    for i, path in enumerate(paths):
        s, d, path_heading = path.project(pos, max_distance=4 * ON_PATH_M + 10.0)
        with np.errstate(invalid="ignore"):
            turn = (yaw - path_heading + np.pi) % (2 * np.pi) - np.pi
            ok = (np.abs(d) <= ON_PATH_M) & (np.abs(turn) <= ON_PATH_HEADING_RAD)
        ok &= np.abs(d) < best_d
        best[ok], best_d[ok], best_s[ok] = i, np.abs(d[ok]), s[ok]
    straight = best < 0
    xy[straight] = pos[straight, None, :] + dist[straight, :, None] * np.stack(
        [np.cos(yaw[straight]), np.sin(yaw[straight])], axis=-1)[:, None, :]
    heading[straight] = yaw[straight, None]
    for i, path in enumerate(paths):
        on = best == i
        if on.any():
            pts = path.point_at(np.concatenate([best_s[on, None], best_s[on, None] + dist[on]], axis=1))
            xy[on] = pts[:, 1:]
            step = np.diff(pts, axis=1)
            moving = np.hypot(step[..., 0], step[..., 1]) > 1e-6
            heading[on] = np.where(moving, np.arctan2(step[..., 1], step[..., 0]), yaw[on, None])
    return xy, heading


def scene_paths():
    """A ring, a road into it, a bend with a conflict-point origin, and two lanes 2 m apart that part after 50 m (an
    object midway between them is 1 m from both: the first path wins the tie)."""
    a = np.linspace(0.0, 2 * np.pi, 90)
    ring = ReferencePath(np.column_stack([30 * np.cos(a), 30 * np.sin(a)]), s_origin=12.5, name="ring")
    road = ReferencePath([[-120.0, 4.0], [-60.0, 2.0], [-31.0, 0.5]], s_origin=80.0, name="road")
    b = np.linspace(0.0, np.pi / 2, 40)
    bend = ReferencePath(np.column_stack([40 + 25 * np.sin(b), -60 + 25 * (1 - np.cos(b))]), name="bend")
    straight = ReferencePath([[0.0, 0.0], [100.0, 0.0]], s_origin=20.0, name="straight on")
    parting = ReferencePath([[0.0, 2.0], [50.0, 2.0], [80.0, 40.0]], name="parting")
    return [ring, road, bend, parting, straight]


@pytest.mark.parametrize("seed", range(6))
def test_all_objects_at_once_equal_each_path_one_at_a_time_to_the_bit(seed):
    rng = np.random.default_rng(seed)
    paths = scene_paths()
    n = 300
    on = rng.integers(0, len(paths), n)  # most objects near a path, along it or not; some anywhere
    states = []
    for j in range(n):
        path = paths[on[j]]
        s = rng.uniform(-path.s_origin - 10.0, path.length - path.s_origin + 10.0)
        p = path.cartesian(s, rng.normal(0.0, 1.5))
        h = path.heading_at(s) + rng.choice([0.0, rng.normal(0.0, 0.5), np.pi])
        if rng.random() < 0.15:
            p, h = rng.uniform(-150.0, 150.0, 2), rng.uniform(-np.pi, np.pi)
        speed = rng.choice([rng.uniform(0.0, 20.0), 0.0, np.nan, np.inf])
        states.append(ObjectState(f"o{j}", 0, float(p[0]), float(p[1]), float(h), float(speed)))
    states.append(ObjectState("on a vertex", 0, *paths[1].xy[1], float(paths[1].heading_at(60.0 - 80.0)), 5.0))
    states += [ObjectState(f"tie{j}", 0, float(x), 1.0, 0.0, 8.0) for j, x in enumerate(rng.uniform(1.0, 45.0, 20))]
    times = np.arange(1, 31) * 0.5
    xy, heading = constant_speed_paths(states, paths, times)
    ref_xy, ref_heading = per_path_reference(states, paths, times)
    assert xy.tobytes() == ref_xy.tobytes() and heading.tobytes() == ref_heading.tobytes()
    tie = xy[-20:]  # the tie's objects follow the parting lane (the first of the two), off the straight one
    assert (tie[:, -1, 1] > 5.0).all()


def test_no_paths_or_no_objects():
    states = [ObjectState("a", 0, 1.0, 2.0, 0.5, 3.0)]
    xy, heading = constant_speed_paths(states, [], np.array([1.0, 2.0]))
    np.testing.assert_allclose(xy[0], [[1 + 3 * np.cos(0.5), 2 + 3 * np.sin(0.5)],
                                       [1 + 6 * np.cos(0.5), 2 + 6 * np.sin(0.5)]])
    assert constant_speed_paths([], scene_paths(), np.array([1.0]))[0].shape == (0, 1, 2)
