"""Build the predictor core for a scene's conflict zones (the glue between scene and predictor).

* :class:`BatchPathTracker`: the online assignment of many objects to one reference path per
  frame, vectorized over objects; the same Schmitt trigger as
  :func:`cpt_predictor.scene.assignment.assign_along_track` (on = enter or (was on and stay)).
* :func:`predictor_for_zones`: a :class:`~cpt_predictor.predictor.Predictor` with two trackers
  per zone (merging and circulating path).
* :func:`track_assignments`: the offline equivalent over a whole track table at once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cpt_predictor.data.cases import CaseParams
from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.predictor import Predictor, PredictorConfig, ZonePaths
from cpt_predictor.scene.assignment import AssignmentParams, _conditions
from cpt_predictor.scene.conflicts import ConflictZone
from cpt_predictor.scene.reference_path import ReferencePath

ROLES = ("merging", "circulating")


def path_key(zone: ConflictZone, role: str) -> str:
    """The predictor's key of a zone's path, e.g. ``rule_50001/merging``."""
    return f"{zone.id}/{role}"


class BatchPathTracker:
    """Many objects on one path, one frame at a time (see :class:`cpt_predictor.predictor.PathTracker`)."""

    def __init__(self, path: ReferencePath, params: AssignmentParams | None = None) -> None:
        """Tracker of ``path`` with the assignment tolerances ``params``."""
        self.path = path
        self.params = params or AssignmentParams()
        self.on: dict[str, bool] = {}

    def update(self, ids: list[str], xy: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(on, s) for the next sample of each object."""
        enter, stay, s, _ = _conditions(self.path, xy, heading, self.params)
        was = np.fromiter((self.on.get(i, False) for i in ids), dtype=bool, count=len(ids))
        on = enter | (was & stay)
        for i, o in zip(ids, on, strict=True):
            self.on[i] = bool(o)
        return on, s

    def forget(self, object_id: str) -> None:
        """Drop one object's state."""
        self.on.pop(object_id, None)

    def reset(self) -> None:
        """Drop every object's state."""
        self.on.clear()


def zone_paths(zones: Sequence[ConflictZone]) -> list[ZonePaths]:
    """The predictor's view of each zone."""
    return [
        ZonePaths(
            zone_id=z.id,
            merging_key=path_key(z, "merging"),
            circulating_key=path_key(z, "circulating"),
            stop_line_s=float("nan") if z.stop_line_s is None else float(z.stop_line_s),
        )
        for z in zones
    ]


def assignment_for(role: str, assignment: AssignmentParams | None = None) -> AssignmentParams:
    """The path-assignment tolerances of a role: ``assignment`` if given, else those the training data uses.

    The interaction cases (:class:`cpt_predictor.data.cases.CaseParams`) judge circulating paths
    with a wider lateral tolerance (ring lanes are wide and drivers keep off the centerline); the
    predictor must see the same pairs as the data it was trained on.
    """
    return assignment if assignment is not None else CaseParams().assignment(role)


def predictor_for_zones(
    zones: Sequence[ConflictZone],
    config: PredictorConfig | None = None,
    assignment: AssignmentParams | None = None,
) -> Predictor:
    """A predictor over the zones, with a batch tracker per path."""
    if not zones:
        raise ValueError("the scene has no conflict zones: nothing to predict")
    trackers = {
        path_key(z, role): BatchPathTracker(z.path(role), assignment_for(role, assignment))
        for z in zones
        for role in ROLES
    }
    return Predictor(zone_paths(zones), trackers, config)


def track_assignments(
    zones: Sequence[ConflictZone], tracks: TrackTable, assignment: AssignmentParams | None = None
) -> list[dict[str, float]]:
    """Per row of ``tracks``: {path key: s} of the paths the object is on at that sample.

    The same Schmitt trigger as :func:`~cpt_predictor.scene.assignment.assign_along_track` run
    on each track's samples in time order (so identical to feeding the rows frame by frame to
    :class:`BatchPathTracker` when every track is fed from its first row), vectorized over all
    rows of all tracks at once: one projection per path, and a segmented trigger.
    """
    n = len(tracks)
    out: list[dict[str, float]] = [{} for _ in range(n)]
    if n == 0:
        return out
    order = np.lexsort((tracks.timestamp_ms, tracks.track_id))
    xy = np.column_stack([tracks.x[order], tracks.y[order]])
    psi = tracks.psi_rad[order]
    k = np.arange(n)
    seg_start = np.maximum.accumulate(np.where(np.r_[True, np.diff(tracks.track_id[order]) != 0], k, 0))
    for z in zones:
        for role in ROLES:
            key = path_key(z, role)
            enter, stay, s, _ = _conditions(z.path(role), xy, psi, assignment_for(role, assignment))
            stay = stay | enter
            last_enter = np.maximum.accumulate(np.where(enter, k, -1))
            last_drop = np.maximum.accumulate(np.where(~stay, k, -1))
            on = (last_enter >= seg_start) & (last_enter > last_drop)
            for row, s_row in zip(order[on].tolist(), s[on].tolist(), strict=True):
                out[row][key] = s_row
    return out
