"""A track table against one reference path: per track, its on-path flag and Frenet (s, d), and its speed.

The interaction cases (:mod:`cpt_predictor.data.cases`), the decision-free segments and the trajectory
evaluation's observed futures read the tracks in this form: every track's samples assigned to one of a
zone's paths by position and heading (:func:`cpt_predictor.scene.assignment.assign_along_track`), with
``s`` signed relative to the path's conflict point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cpt_predictor.data.tracks import TrackTable


@dataclass(eq=False)
class PathTrack:
    """One vehicle's samples against one path: time, on-path flag, Frenet s, d and speed."""

    track_id: int
    t_ms: np.ndarray
    on: np.ndarray
    s: np.ndarray
    d: np.ndarray
    v: np.ndarray


def _separated(tracks: TrackTable) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """All rows' positions and headings, one NaN row after each track; and each track's row range."""
    starts = tracks._track_starts()
    n_tracks = starts.shape[0] - 1
    n = len(tracks)
    pos = np.arange(n) + np.repeat(np.arange(n_tracks), np.diff(starts))  # row -> index with separators
    xy = np.full((n + n_tracks, 2), np.nan)
    psi = np.full(n + n_tracks, np.nan)
    xy[pos, 0], xy[pos, 1], psi[pos] = tracks.x, tracks.y, tracks.psi_rad
    return xy, psi, pos, starts


def path_tracks(path: Any, tracks: TrackTable, assignment: Any = None) -> list[PathTrack]:
    """The on-path flag and Frenet (s, d) against ``path`` (a scene ReferencePath) of every track on it.

    ``assignment``: :class:`cpt_predictor.scene.assignment.AssignmentParams` (None: defaults).
    Tracks never on the path are left out.  The assignment runs once over all rows, with a
    NaN sample (off every path) between tracks so that its hysteresis restarts per track --
    the same result as :func:`~cpt_predictor.scene.assignment.assign_along_track` per track.
    """
    from cpt_predictor.scene.assignment import assign_along_track

    if len(tracks) == 0:
        return []
    xy, psi, pos, starts = _separated(tracks)
    on_all, s_all, d_all = assign_along_track(path, xy, psi, assignment)
    on, s, d = on_all[pos], s_all[pos], d_all[pos]
    speed = tracks.speed
    counts = np.add.reduceat(on.astype(np.int64), starts[:-1])
    out = []
    for k in np.flatnonzero(counts):
        lo, hi = int(starts[k]), int(starts[k + 1])
        out.append(PathTrack(int(tracks.track_id[lo]), tracks.timestamp_ms[lo:hi], on[lo:hi], s[lo:hi], d[lo:hi],
                             speed[lo:hi]))
    return out
