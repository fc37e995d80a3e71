"""INTERACTION data: track files, interaction cases, frames, splits and decision-free segments.

* :mod:`~cpt_predictor.data.tracks`: read/write INTERACTION vehicle track files (:class:`TrackTable`);
* :mod:`~cpt_predictor.data.cases`: target/interacting pairs at a scene's conflict zones;
* :mod:`~cpt_predictor.data.frames`: the paper's 1 s windows (:class:`FrameSet`);
* :mod:`~cpt_predictor.data.splits`: experiment 1 (by pair) and 2 (shuffled frames) splits;
* :mod:`~cpt_predictor.data.segments`: decision-free segments for learning the utility.

:func:`extract_file` is a pure function of (scene, file): run it per file in parallel workers if
wanted (each worker building its own scene) and combine with :func:`combine_extractions`;
:func:`extract_dataset` does it sequentially.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cpt_predictor.data.cases import (
    DROP_REASONS,
    MAX_ARRIVAL_GAP_S,
    MAX_INTERACTING_DIST_M,
    MAX_TARGET_DIST_M,
    MIN_APPROACH_M,
    CaseParams,
    InteractionCase,
    PathTrack,
    extract_cases,
    zone_path_tracks,
    zones_path_tracks,
)
from cpt_predictor.data.frames import WINDOW, FrameSet, frames_from_cases
from cpt_predictor.data.segments import HORIZON, Segment, decision_free_segments, stack_segments
from cpt_predictor.data.splits import (
    case_groups,
    case_split_to_frames,
    case_splits_to_frames,
    frames_of_cases,
    split_by_pair,
    split_pairs_holdout,
    split_shuffled_frames,
)
from cpt_predictor.data.tracks import COLUMNS, TrackFileError, TrackTable, read_tracks, write_tracks

if TYPE_CHECKING:  # the route model's data (scipy.optimize) is imported where it is used
    from cpt_predictor.data.passages import RouteSamples


@dataclass(eq=False)
class FileExtraction:
    """What :func:`extract_file` got from one track file."""

    file: str
    n_rows: int
    cases: list[InteractionCase]
    counts: Counter = field(default_factory=Counter)
    segments: list[Segment] = field(default_factory=list)
    #: seconds spent reading, assigning tracks to paths, and pairing
    seconds: dict[str, float] = field(default_factory=dict)
    #: the vehicles on the circulating paths before the CP, the route model's data (``routes=True``)
    route_samples: RouteSamples | None = None


def extract_file(
    scene: Any,
    track_path: str | os.PathLike[str],
    params: CaseParams | None = None,
    segments: bool = False,
    segment_horizon: int = HORIZON,
    routes: bool = False,
) -> FileExtraction:
    """Read one track file and extract its interaction cases (and decision-free segments, and the route
    model's samples, :func:`~cpt_predictor.data.passages.route_samples`, if asked).

    Cases are labelled with the file's name (not its directory).
    """
    params = params or CaseParams()
    name = Path(track_path).name
    t0 = time.perf_counter()
    tracks = read_tracks(track_path)
    t1 = time.perf_counter()
    by_zone = zones_path_tracks(scene.zones, tracks, params)
    t2 = time.perf_counter()
    counts: Counter = Counter()
    cases = extract_cases(scene, tracks, name, params, counts=counts, path_tracks_by_zone=by_zone)
    segs = (
        decision_free_segments(scene, tracks, name, horizon=segment_horizon, params=params, path_tracks_by_zone=by_zone)
        if segments
        else []
    )
    routes_of_file = None
    if routes:
        from cpt_predictor.data.passages import PassageTable, route_samples

        routes_of_file = route_samples(PassageTable.from_tracks(scene, tracks, params, path_tracks_by_zone=by_zone),
                                       name)
    t3 = time.perf_counter()
    return FileExtraction(name, len(tracks), cases, counts, segs, {"read": t1 - t0, "assign": t2 - t1, "pair": t3 - t2},
                          routes_of_file)


def combine_extractions(
    parts: Sequence[FileExtraction], window: int = WINDOW, stride: int = 1
) -> tuple[list[InteractionCase], FrameSet]:
    """All cases of ``parts`` in order, and their frames (``case_index`` into the combined list)."""
    cases = [c for p in parts for c in p.cases]
    return cases, frames_from_cases(cases, window=window, stride=stride)


def extract_dataset(
    scene: Any,
    track_paths: Sequence[str | os.PathLike[str]],
    params: CaseParams | None = None,
    window: int = WINDOW,
    stride: int = 1,
    counts: Counter | None = None,
) -> tuple[list[InteractionCase], FrameSet]:
    """Cases and frames from several track files of one scene (sequential :func:`extract_file`).

    Drop reasons of all files are added to ``counts`` if given.
    """
    parts = [extract_file(scene, p, params) for p in track_paths]
    if counts is not None:
        for p in parts:
            counts.update(p.counts)
    return combine_extractions(parts, window=window, stride=stride)


__all__ = [
    "COLUMNS",
    "DROP_REASONS",
    "HORIZON",
    "MAX_ARRIVAL_GAP_S",
    "MAX_INTERACTING_DIST_M",
    "MAX_TARGET_DIST_M",
    "MIN_APPROACH_M",
    "WINDOW",
    "CaseParams",
    "FileExtraction",
    "FrameSet",
    "InteractionCase",
    "PathTrack",
    "Segment",
    "TrackFileError",
    "TrackTable",
    "case_groups",
    "case_split_to_frames",
    "case_splits_to_frames",
    "combine_extractions",
    "decision_free_segments",
    "extract_cases",
    "extract_dataset",
    "extract_file",
    "frames_from_cases",
    "frames_of_cases",
    "read_tracks",
    "split_by_pair",
    "split_pairs_holdout",
    "split_shuffled_frames",
    "stack_segments",
    "write_tracks",
    "zone_path_tracks",
    "zones_path_tracks",
]
