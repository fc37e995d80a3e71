"""The predicted path of an object in no pair: along its path at constant speed (no ROS import).

``PredictedObjects`` must hold every tracked object (a planner plans around what it contains), but
the model predicts only the targets at a conflict point. Every other object gets one path, with
confidence 1, over the same horizon and step as the modes:

* an object on one of the map's reference paths (the zones' merging and circulating paths: lanelet
  chains through the routing graph) within :data:`ON_PATH_M` of it and heading within
  :data:`ON_PATH_HEADING_RAD` of its direction moves along that path at its current speed
  (the nearest such path; the heading of each pose is the direction of its step along the path);
* any other object (off the paths, or moving against them) moves in a straight line along its
  heading at its current speed, as Autoware's ``map_based_prediction`` does for objects off the lanes.

An object whose speed is not finite stands still.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.scene.reference_path import ReferencePath

#: Lateral distance (m) within which an object is taken to drive on a path.
ON_PATH_M = 2.0
#: Heading difference (rad) within which an object drives along a path (not across or against it).
ON_PATH_HEADING_RAD = np.pi / 4


def constant_speed_paths(states: Sequence[ObjectState], paths: Sequence[ReferencePath],
                         times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xy (n, k, 2), heading (n, k)) of each state at ``times`` (s after its stamp): module docstring."""
    n, k = len(states), len(times)
    xy = np.empty((n, k, 2))
    heading = np.empty((n, k))
    if n == 0:
        return xy, heading
    pos = np.array([[s.x, s.y] for s in states], dtype=float)
    yaw = np.array([s.heading for s in states], dtype=float)
    speed = np.array([s.speed if np.isfinite(s.speed) else 0.0 for s in states], dtype=float)
    dist = speed[:, None] * np.asarray(times, dtype=float)[None, :]
    best = np.full(n, -1)
    best_d = np.full(n, np.inf)
    best_s = np.zeros(n)
    for i, path in enumerate(paths):
        s, d, path_heading = path.project(pos, max_distance=4 * ON_PATH_M + 10.0)
        with np.errstate(invalid="ignore"):  # NaN: far from the path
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
            s_k = best_s[on, None] + dist[on]
            pts = path.point_at(np.concatenate([best_s[on, None], s_k], axis=1))  # now, then each step
            xy[on] = pts[:, 1:]
            step = np.diff(pts, axis=1)  # the heading of each step: the path's direction there
            moving = np.hypot(step[..., 0], step[..., 1]) > 1e-6
            heading[on] = np.where(moving, np.arctan2(step[..., 1], step[..., 0]), yaw[on, None])
    return xy, heading
