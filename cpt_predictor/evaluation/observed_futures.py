"""The observed futures of the recordings' targets: what the trajectory evaluation scores the modes against.

:func:`frames_and_futures` reads a map's track files once: the frames of every case (as ``evaluate``
extracts them), each target's samples on its merging path (:class:`~cpt_predictor.data.path_tracks.PathTrack`) and
its recorded map positions (:class:`TrackPositions`).  Per frame, :func:`frame_futures` is T's observed s
along the path at k step after the window (a prefix: it ends at the first step not observed) and
:func:`frame_positions` its recorded state on the map (the two truths of
:mod:`cpt_predictor.evaluation.trajectories`, whose docstring defines them).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cpt_predictor.data.cases import MAX_GAP_MS, MAX_OFF_PATH_MS, bridge_off_path
from cpt_predictor.data.frames import FrameSet
from cpt_predictor.data.path_tracks import PathTrack

#: s going back by more than this (m) from one step to the next ends the observed future (the projection
#: jumped back to the path's start past its end).
MAX_BACKWARD_M = 1.0

FutureKey = tuple[str, str, int]  # (file, zone_id, target track id)


def observed_future(track: PathTrack, t_now_ms: np.ndarray, step_ms: float, n: int,
                    max_gap_ms: float = MAX_GAP_MS) -> np.ndarray:
    """(F, n) the track's s at t_now + k * step_ms, k = 1..n; NaN from the first step not observed.

    A sample counts if it is on the path (short off-path spells bridged as in the case extraction) with
    a finite s; between two counted samples at most ``max_gap_ms`` apart s is interpolated linearly.
    """
    t = np.asarray(track.t_ms, dtype=float)
    on = bridge_off_path(track.on, track.t_ms, track.s, float(MAX_OFF_PATH_MS)) & np.isfinite(track.s)
    tau = np.asarray(t_now_ms, dtype=float)[:, None] + step_ms * np.arange(1, n + 1)[None, :]
    i = np.searchsorted(t, tau, side="right") - 1  # last sample at or before tau
    i = np.clip(i, 0, len(t) - 1)
    j = np.clip(i + 1, 0, len(t) - 1)
    exact = t[i] == tau
    between = (t[i] < tau) & (t[j] > tau) & on[j] & (t[j] - t[i] <= max_gap_ms)
    ok = on[i] & (exact | between)
    frac = np.where(between, (tau - t[i]) / np.where(t[j] > t[i], t[j] - t[i], 1.0), 0.0)
    s = np.where(ok, track.s[i] + frac * (track.s[j] - track.s[i]), np.nan)
    prev = np.concatenate([np.interp(np.asarray(t_now_ms, dtype=float), t, track.s)[:, None], s[:, :-1]], axis=1)
    ok &= ~(s < prev - MAX_BACKWARD_M)
    ok = np.cumprod(ok, axis=1).astype(bool)  # a prefix: the future ends at its first gap
    return np.where(ok, s, np.nan)


def frame_futures(frames: FrameSet, tracks: dict[FutureKey, PathTrack], step_s: float, n: int) -> np.ndarray:
    """(F, n) T's observed future s of every frame (NaN where not observed, all NaN without its track)."""
    out = np.full((len(frames), n), np.nan)
    keys = list(zip(frames.file.tolist(), frames.zone_id.tolist(), frames.target_id.tolist(), strict=True))
    groups: dict[FutureKey, list[int]] = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    for k, rows in groups.items():
        track = tracks.get(k)
        if track is not None:
            idx = np.asarray(rows)
            out[idx] = observed_future(track, frames.t_ms[idx], step_s * 1000.0, n)
    return out


@dataclass(eq=False)
class TrackPositions:
    """One track's recorded map positions: time (ms), x, y (m), heading (rad) and speed (m/s)."""

    t_ms: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    speed: np.ndarray


TrackKey = tuple[str, int]  # (file, track id)


class TrajectoryData(NamedTuple):
    """What the trajectory evaluation reads of the recordings (:func:`frames_and_futures`)."""

    frames: FrameSet
    tracks: dict[FutureKey, PathTrack]  # each target's samples on its merging path
    positions: dict[TrackKey, TrackPositions]  # each target's recorded map positions
    paths: dict[str, Any]  # zone id -> the merging path extended along the map (formats.modes.forecast_paths)


def frames_and_futures(map_path: str, track_paths: Sequence[str], progress: bool = True) -> TrajectoryData:
    """The frames of every case of the track files (as ``evaluate`` extracts them) and each target's futures.

    The same cases as :func:`cpt_predictor.commands.evaluate.frames_from_recordings` (the path assignment is
    computed once per file and reused), plus the merging-path track of every target, keyed by
    (file, zone id, track id), for :func:`frame_futures`, its recorded map positions, keyed by (file, track
    id), for :func:`frame_positions`, and the zones' forecast paths.
    """
    from tqdm import tqdm

    from cpt_predictor.data import read_tracks
    from cpt_predictor.data.cases import extract_cases, zone_path_tracks
    from cpt_predictor.data.frames import frames_from_cases
    from cpt_predictor.formats.modes import forecast_paths
    from cpt_predictor.scene import Scene

    scene = Scene.from_map(map_path)
    cases = []
    tracks: dict[FutureKey, PathTrack] = {}
    positions: dict[TrackKey, TrackPositions] = {}
    for path in tqdm(list(track_paths), desc=f"cases {Path(map_path).stem}", unit="file", disable=not progress):
        table = read_tracks(path)
        name = os.path.basename(path)
        by_zone = {str(z.id): zone_path_tracks(z, table) for z in scene.zones}
        file_cases = extract_cases(scene, table, name, path_tracks_by_zone=by_zone)
        cases.extend(file_cases)
        merging = {(str(z), pt.track_id): pt for z, (m, _) in by_zone.items() for pt in m}
        targets = set()
        for c in file_cases:
            tracks[(name, c.zone_id, c.target_id)] = merging[(c.zone_id, c.target_id)]
            targets.add(int(c.target_id))
        starts = np.flatnonzero(np.r_[True, np.diff(table.track_id) != 0, True])
        speed = table.speed
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            tid = int(table.track_id[a])
            if tid in targets:
                positions[(name, tid)] = TrackPositions(table.timestamp_ms[a:b].astype(float), table.x[a:b],
                                                        table.y[a:b], table.psi_rad[a:b], speed[a:b])
    return TrajectoryData(frames_from_cases(cases), tracks, positions, forecast_paths(scene.zones, scene.lanelet_map))


def frame_positions(frames: FrameSet, positions: dict[TrackKey, TrackPositions], step_s: float, n: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x, y, psi, speed), each (F, n): T's recorded state at t_now + k * step_s, k = 1..n (NaN past its track).

    Between two samples at most :data:`~cpt_predictor.data.cases.MAX_GAP_MS` apart the state is interpolated
    linearly (the heading along the shorter way round); a time without such samples is NaN.
    """
    out = [np.full((len(frames), n), np.nan) for _ in range(4)]
    groups: dict[TrackKey, list[int]] = {}
    for i, k in enumerate(zip(frames.file.tolist(), frames.target_id.tolist(), strict=True)):
        groups.setdefault((k[0], int(k[1])), []).append(i)
    for key, rows in groups.items():
        tr = positions.get(key)
        if tr is None or len(tr.t_ms) == 0:
            continue
        idx = np.asarray(rows)
        tau = frames.t_ms[idx].astype(float)[:, None] + step_s * 1000.0 * np.arange(1, n + 1)[None, :]
        i = np.clip(np.searchsorted(tr.t_ms, tau, side="right") - 1, 0, len(tr.t_ms) - 1)
        j = np.clip(i + 1, 0, len(tr.t_ms) - 1)
        exact = tr.t_ms[i] == tau
        between = (tr.t_ms[i] < tau) & (tr.t_ms[j] > tau) & (tr.t_ms[j] - tr.t_ms[i] <= MAX_GAP_MS)
        frac = np.where(between, (tau - tr.t_ms[i]) / np.where(tr.t_ms[j] > tr.t_ms[i], tr.t_ms[j] - tr.t_ms[i], 1.0),
                        0.0)
        ok = exact | between
        dpsi = np.angle(np.exp(1j * (tr.psi[j] - tr.psi[i])))
        for arr, a, d in ((out[0], tr.x[i], tr.x[j] - tr.x[i]), (out[1], tr.y[i], tr.y[j] - tr.y[i]),
                          (out[2], tr.psi[i], dpsi), (out[3], tr.speed[i], tr.speed[j] - tr.speed[i])):
            arr[idx] = np.where(ok, a + frac * d, np.nan)
    return out[0], out[1], out[2], out[3]
