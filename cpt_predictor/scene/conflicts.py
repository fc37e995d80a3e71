"""Conflict zones: a merging and a circulating reference path and the point where they meet.

A :class:`ConflictZone` pairs the MERGING path (driven by the target, which yields by rule) with the
CIRCULATING path (the interacting vehicle, which has right of way).  Both paths have ``s == 0`` at the
conflict point (the paper's shared zero, Fig. 5).  :func:`zone_from_polylines` builds one from two
polylines; zones come from two sources:

* :func:`~cpt_predictor.scene.map_zones.conflicts_from_map`: the RightOfWay regulatory elements of a
  Lanelet2 map;
* :func:`~cpt_predictor.scene.zone_file.conflicts_from_yaml`: explicit lanelet-ID sequences (needs the
  map) or plain polylines.

Where two centerlines meet is :mod:`cpt_predictor.scene.conflict_geometry`'s business.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from cpt_predictor.scene.conflict_geometry import DEFAULT_MERGE_LENGTH, DEFAULT_MERGE_TOLERANCE, conflict_point
from cpt_predictor.scene.polylines import smoothed_for_projection
from cpt_predictor.scene.reference_path import ReferencePath
from cpt_predictor.scene.routes import PathExit

Role = Literal["merging", "circulating"]
#: The two paths of a zone, in the order the scene lists them.
ROLES: tuple[Role, Role] = ("merging", "circulating")


def path_key(zone_id: str, role: Role) -> str:
    """Key (and name) of a zone's path: ``"<zone id>/<role>"``, e.g. ``rule_50001/merging``."""
    return f"{zone_id}/{role}"


#: Default coverage of the reference paths built from a map (m of path before/after the conflict point).
DEFAULT_BEFORE_MERGING = 40.0
DEFAULT_BEFORE_CIRCULATING = 60.0
DEFAULT_AFTER = 20.0
#: Gaussian smoothing (m) of reference paths built from Lanelet2 centerlines (which kink where lanelets join).
DEFAULT_SMOOTHING = 2.0
#: ... increased until the paths' radius of curvature is at least this (m): the projection of points up to
#: this far inside a curve is then continuous in s (vehicles in the wide FT ring drive ~6-7 m inside its centerline).
DEFAULT_MIN_RADIUS = 8.0


#: The kinds of conflict zone (:attr:`ConflictZone.kind`).
SCENE_KINDS = ("roundabout", "junction")


class ConflictError(ValueError):
    """A conflict zone cannot be built (bad YAML, paths that never meet, ...); the message says where."""

    user_facing = True


class SceneWarning(UserWarning):
    """Something in a map or scene file was skipped (e.g. a rule whose paths never meet)."""


@dataclass(frozen=True, eq=False)
class ConflictZone:
    """A merging path, a circulating path, and their conflict point (``s == 0`` on both).

    Attributes:
        id: zone name, e.g. ``"rule_50001"``.
        merging: the target's path (yields by rule).
        circulating: the interacting vehicle's path (right of way).
        point: (2,) conflict point.
        stop_line_s: signed s (<= 0) of the stop line on the merging path, if known.
        rule_id: id of the RightOfWay regulatory element the zone comes from, if any.
        circulating_exits: where the circulating path can be left before the conflict point
            (:func:`cpt_predictor.scene.routes.scene_exits`; set by :meth:`Scene.from_map`).
        kind: ``"roundabout"`` (an entry against the ring, and any zone given explicitly) or
            ``"junction"`` (:mod:`cpt_predictor.scene.junction_zones`): which shipped model predicts it
            (:func:`cpt_predictor.model.model_file.default_model_path`).

    """

    id: str
    merging: ReferencePath
    circulating: ReferencePath
    point: np.ndarray
    stop_line_s: float | None = None
    rule_id: int | None = None
    circulating_exits: tuple[PathExit, ...] = ()
    kind: str = "roundabout"

    def __post_init__(self) -> None:
        if self.kind not in SCENE_KINDS:
            raise ConflictError(f"zone {self.id!r}: kind must be one of {SCENE_KINDS}, got {self.kind!r}")
        pt = np.asarray(self.point, dtype=float).reshape(-1)
        if pt.shape != (2,) or not np.all(np.isfinite(pt)):
            raise ConflictError(f"zone {self.id!r}: point must be 2 finite numbers, got {self.point!r}")
        pt.setflags(write=False)
        object.__setattr__(self, "point", pt)
        if self.stop_line_s is not None:
            s = float(self.stop_line_s)
            if not np.isfinite(s) or s > 0:
                raise ConflictError(
                    f"zone {self.id!r}: stop_line_s must be a finite number <= 0, got {self.stop_line_s!r}"
                )
            object.__setattr__(self, "stop_line_s", s)

    @property
    def yield_line_s(self) -> float | None:
        """Where the model holds a yielding target: the stop line at a roundabout entry (or a zone given
        explicitly); none at a junction, where the target waits at the edge of the conflicting lane (the
        conflict point minus the zone's margin; on DR_USA_Intersection_GL that fits the decisions better than
        the stop line: docs/model.md, section 9).  The cases and the predictor give the model this line."""
        return None if self.kind == "junction" else self.stop_line_s

    def path(self, role: Role) -> ReferencePath:
        """The path of ``role`` (``"merging"`` or ``"circulating"``)."""
        if role == "merging":
            return self.merging
        if role == "circulating":
            return self.circulating
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")

    def coverage(self) -> dict[str, float]:
        """Metres of each path before (``*_before``) and after (``*_after``) the conflict point."""
        return {
            "merging_before": self.merging.s_origin,
            "merging_after": self.merging.s_end,
            "circulating_before": self.circulating.s_origin,
            "circulating_after": self.circulating.s_end,
        }


def zone_from_polylines(
    zone_id: str,
    merging_xy: ArrayLike,
    circulating_xy: ArrayLike,
    *,
    conflict_xy: ArrayLike | None = None,
    stop_line_s: float | None = None,
    rule_id: int | None = None,
    merging_lanelets: tuple[int, ...] = (),
    circulating_lanelets: tuple[int, ...] = (),
    merge_tolerance: float = DEFAULT_MERGE_TOLERANCE,
    merge_length: float = DEFAULT_MERGE_LENGTH,
    smoothing: float = 0.0,
    min_radius: float = DEFAULT_MIN_RADIUS,
    kind: str = "roundabout",
) -> ConflictZone:
    """A zone from two polylines; the conflict point is computed (:func:`conflict_point`) unless given.

    With ``conflict_xy`` the origin of each path is the projection of that point onto it.  With
    ``smoothing`` > 0 (m) the conflict point is found on the given polylines, then both paths are
    smoothed (:func:`~cpt_predictor.scene.polylines.smoothed_for_projection`, up to a radius of
    curvature of ``min_radius``) and their origins are the projections of that point onto them.
    """
    m = ReferencePath(merging_xy, name=path_key(zone_id, "merging"), lanelet_ids=merging_lanelets)
    c = ReferencePath(circulating_xy, name=path_key(zone_id, "circulating"), lanelet_ids=circulating_lanelets)
    if smoothing > 0:
        if conflict_xy is None:
            geo = conflict_point(m.xy, c.xy, merge_tolerance, merge_length)
            if geo is None:
                raise ConflictError(_never_meet(zone_id, merge_tolerance, merge_length))
            conflict_xy = geo.point
        pt = np.asarray(conflict_xy, dtype=float).reshape(-1)
        paths = []
        for p in (m, c):
            s0 = float(p.frenet(pt)[0]) + p.s_origin
            xy, _ = smoothed_for_projection(p.xy, s0, pt, smoothing, min_radius, (s0, p.length - s0))
            paths.append(ReferencePath(xy, name=p.name, lanelet_ids=p.lanelet_ids))
        m, c = paths
    if conflict_xy is not None:
        pt = np.asarray(conflict_xy, dtype=float).reshape(-1)
        if pt.shape != (2,) or not np.all(np.isfinite(pt)):
            raise ConflictError(f"zone {zone_id!r}: conflict point must be [x, y], got {conflict_xy!r}")
        sm = float(m.frenet(pt)[0])
        sc = float(c.frenet(pt)[0])
    else:
        geo = conflict_point(m.xy, c.xy, merge_tolerance, merge_length)
        if geo is None:
            raise ConflictError(_never_meet(zone_id, merge_tolerance, merge_length))
        pt, sm, sc = geo.point, geo.s_merging, geo.s_circulating
    return ConflictZone(
        id=zone_id,
        merging=m.with_origin(sm),
        circulating=c.with_origin(sc),
        point=pt,
        stop_line_s=stop_line_s,
        rule_id=rule_id,
        kind=kind,
    )


def _never_meet(zone_id: str, merge_tolerance: float, merge_length: float) -> str:
    return (f"zone {zone_id!r}: the merging and circulating paths never meet (no crossing, and never within "
            f"{merge_tolerance} m for {merge_length} m); give the conflict point explicitly")
