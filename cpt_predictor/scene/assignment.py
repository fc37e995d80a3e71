"""Which reference path a vehicle drives on: position AND heading, with hysteresis over time.

In a roundabout the nearest lanelet alone is ambiguous (an entry lane runs next to the ring, the
ring passes an exit), so a sample is *on* a path only if it is laterally close to it **and** heads
along it.  Over time a Schmitt trigger keeps the assignment stable: a vehicle joins a path when it is
within the (tight) entry tolerances and leaves it only when it leaves the (wider) exit tolerances.
An object may be on several paths at once (the circulating paths of different zones overlap); each
path is judged on its own.

Three interfaces with identical results for the same samples:

* :func:`path_membership`: stateless, vectorized over any leading axes (entry tolerances only);
* :func:`assign_along_track`: one track's time series, with hysteresis (:func:`assign_along_tracks`:
  many tracks in one call);
* :class:`PathTracker`: online, one sample at a time (the ROS node), with hysteresis.

All three (and the batch trackers of :mod:`cpt_predictor.online.scene_predictor`) judge a sample with
:func:`assignment_conditions` and differ only in how they run the Schmitt trigger over time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cpt_predictor.scene.reference_path import ReferencePath, wrap_angle

#: Largest |d| (m) to join a path (about half a lane).
DEFAULT_LATERAL_TOL = 1.75
#: Largest |heading - path heading| (rad) to join a path.
DEFAULT_HEADING_TOL = math.radians(45.0)
#: The exit tolerances of the hysteresis are the entry tolerances times this factor (unless given).
HYSTERESIS_FACTOR = 1.5
#: A sample can be on the path up to this far (m) beyond its first / last point (on the straight extensions).
DEFAULT_END_MARGIN = 2.0
#: Samples farther than this (m) from every path vertex get s = d = NaN (and are off the path): skipping
#: them is what makes whole-dataset assignment fast.
DEFAULT_SEARCH_RADIUS = 25.0


@dataclass(frozen=True)
class AssignmentParams:
    """Tolerances of the path assignment (see the module constants for the defaults)."""

    lateral_tol: float = DEFAULT_LATERAL_TOL
    heading_tol: float = DEFAULT_HEADING_TOL
    lateral_tol_exit: float | None = None
    heading_tol_exit: float | None = None
    end_margin: float = DEFAULT_END_MARGIN
    search_radius: float = DEFAULT_SEARCH_RADIUS

    def __post_init__(self) -> None:
        for name in ("lateral_tol", "heading_tol", "end_margin", "search_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0 and not math.isnan(v)):
                raise ValueError(f"AssignmentParams.{name} must be a number >= 0, got {v!r}")
        if self.lateral_tol_exit is None:
            object.__setattr__(self, "lateral_tol_exit", self.lateral_tol * HYSTERESIS_FACTOR)
        if self.heading_tol_exit is None:
            object.__setattr__(self, "heading_tol_exit", min(math.pi, self.heading_tol * HYSTERESIS_FACTOR))
        if not self.lateral_tol_exit >= self.lateral_tol:
            raise ValueError(f"AssignmentParams.lateral_tol_exit ({self.lateral_tol_exit}) must be >= lateral_tol "
                             f"({self.lateral_tol})")
        if not self.heading_tol_exit >= self.heading_tol:
            raise ValueError(f"AssignmentParams.heading_tol_exit ({self.heading_tol_exit}) must be >= heading_tol "
                             f"({self.heading_tol})")
        if self.search_radius < self.lateral_tol_exit:
            raise ValueError(f"AssignmentParams.search_radius ({self.search_radius}) must be >= lateral_tol_exit "
                             f"({self.lateral_tol_exit})")


def _params(params: AssignmentParams | None, overrides: dict) -> AssignmentParams:
    if params is None:
        return AssignmentParams(**overrides)
    if overrides:
        from dataclasses import replace

        return replace(params, **overrides)
    return params


def path_params(path: ReferencePath, p: AssignmentParams) -> AssignmentParams:
    """The tolerances ``p`` for ``path``: a path that knows its lane's width is judged by it.

    A path with ``half_width > 0`` (the junction routes of :mod:`cpt_predictor.scene.junction_zones`)
    takes vehicles within ``max(DEFAULT_LATERAL_TOL, half_width)`` of it as on it, whatever the role's
    default (a circulating path's wide default is meant for ring lanelets; at a junction it would put
    the adjacent lane's traffic on the path): DR_USA_Intersection_GL's south approach is 8 m wide at
    its stop line, where left-turners wait 4 m off its centerline.  Other paths keep ``p``.
    """
    hw = path.half_width
    if hw <= 0:
        return p
    from dataclasses import replace

    tol = max(DEFAULT_LATERAL_TOL, hw)
    exit_tol = tol * HYSTERESIS_FACTOR
    return replace(p, lateral_tol=tol, lateral_tol_exit=exit_tol, search_radius=max(p.search_radius, exit_tol))


def assignment_conditions(
    path: ReferencePath, xy: ArrayLike, heading: ArrayLike, p: AssignmentParams
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """``(enter, stay, s, d)`` per sample: the two inputs of the hysteresis, and the Frenet coordinates.

    ``enter``: within the entry tolerances (``lateral_tol``, ``heading_tol``); ``stay``: within the
    exit tolerances (``lateral_tol_exit``, ``heading_tol_exit``); both also require ``s`` within
    ``end_margin`` of the path's ends.  ``s``, ``d`` as :meth:`ReferencePath.project` with
    ``max_distance = p.search_radius`` (NaN farther away, and then off).  Stateless and vectorized
    over samples (``xy`` (..., 2), ``heading`` (...)); every assignment interface here, and the batch
    trackers of :mod:`cpt_predictor.online.scene_predictor`, apply their Schmitt trigger to these.
    The tolerances are those of :func:`path_params` (``p`` widened to the path's lane).
    """
    p = path_params(path, p)
    s, d, path_heading = path.project(xy, max_distance=p.search_radius)
    h = np.asarray(heading, dtype=float)
    dh = np.abs(wrap_angle(h - path_heading))
    ad = np.abs(d)
    with np.errstate(invalid="ignore"):
        inside = (s >= path.s_start - p.end_margin) & (s <= path.s_end + p.end_margin)
        enter = inside & (ad <= p.lateral_tol) & (dh <= p.heading_tol)
        stay = inside & (ad <= p.lateral_tol_exit) & (dh <= p.heading_tol_exit)
    return enter, stay, s, d


def path_membership(
    path: ReferencePath,
    xy: ArrayLike,
    heading: ArrayLike,
    lateral_tol: float = DEFAULT_LATERAL_TOL,
    heading_tol: float = DEFAULT_HEADING_TOL,
    *,
    end_margin: float = DEFAULT_END_MARGIN,
    search_radius: float = DEFAULT_SEARCH_RADIUS,
) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """``(on, s, d)`` per sample, without memory: on = ``|d| <= lateral_tol`` and heading within ``heading_tol``.

    ``xy`` has shape ``(..., 2)`` and ``heading`` (rad) shape ``(...)``; ``s`` is signed relative to
    the conflict point.  Samples beyond the path's ends by more than ``end_margin`` are off it;
    samples farther than ``search_radius`` from the path get ``s = d = NaN``.
    """
    p = AssignmentParams(lateral_tol=lateral_tol, heading_tol=heading_tol, end_margin=end_margin,
                         search_radius=max(search_radius, lateral_tol * HYSTERESIS_FACTOR))
    enter, _, s, d = assignment_conditions(path, xy, heading, p)
    return enter, s, d


def hysteresis(enter: ArrayLike, stay: ArrayLike, initial: bool = False) -> NDArray[np.bool_]:
    """Schmitt trigger along the last axis: on from an ``enter`` sample until the first sample not in ``stay``.

    ``enter`` must imply ``stay``.  ``initial`` is the state before the first sample.
    """
    enter = np.asarray(enter, dtype=bool)
    stay = np.asarray(stay, dtype=bool) | enter
    n = enter.shape[-1]
    k = np.arange(n)
    last_enter = np.maximum.accumulate(np.where(enter, k, -1), axis=-1)
    last_drop = np.maximum.accumulate(np.where(~stay, k, -2 if initial else -1), axis=-1)
    if initial:
        return last_enter > last_drop
    return (last_enter > last_drop) & (last_enter >= 0)


def assign_along_track(
    path: ReferencePath,
    xy: ArrayLike,
    heading: ArrayLike,
    params: AssignmentParams | None = None,
    **overrides: float,
) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """``(on, s, d)`` for one track's samples in time order (``xy`` (n, 2), ``heading`` (n,)), with hysteresis.

    A sample is on the path when it is within the entry tolerances (``lateral_tol``, ``heading_tol``),
    or when the previous sample was on it and this one is within the exit tolerances
    (``lateral_tol_exit``, ``heading_tol_exit``; :class:`AssignmentParams`).  Keyword overrides
    (e.g. ``lateral_tol=2.0``) replace fields of ``params``.  Same results as feeding the samples to a
    :class:`PathTracker` one by one.
    """
    p = _params(params, overrides)
    pts = np.asarray(xy, dtype=float)
    h = np.asarray(heading, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or h.shape != (pts.shape[0],):
        raise ValueError(f"assign_along_track: need xy (n, 2) and heading (n,), got {pts.shape} and {h.shape}")
    enter, stay, s, d = assignment_conditions(path, pts, h, p)
    return hysteresis(enter, stay), s, d


def assign_along_tracks(
    path: ReferencePath,
    xy: ArrayLike,
    heading: ArrayLike,
    starts: ArrayLike,
    params: AssignmentParams | None = None,
    **overrides: float,
) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`assign_along_track` for many tracks stored one after another, in one vectorized call.

    ``starts`` are the indices of each track's first sample (the hysteresis restarts there, off the
    path).  Same results as calling :func:`assign_along_track` on each track's slice, but without the
    per-call overhead (much faster for thousands of short tracks).
    """
    p = _params(params, overrides)
    pts = np.asarray(xy, dtype=float)
    h = np.asarray(heading, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or h.shape != (pts.shape[0],):
        raise ValueError(f"assign_along_tracks: need xy (n, 2) and heading (n,), got {pts.shape} and {h.shape}")
    first = np.asarray(starts, dtype=np.int64).reshape(-1)
    n = len(pts)
    if len(first) and (first.min() < 0 or first.max() >= max(n, 1) or np.any(np.diff(first) <= 0)):
        raise ValueError("assign_along_tracks: starts must be increasing indices into the samples")
    enter, stay, s, d = assignment_conditions(path, pts, h, p)
    k2 = 2 * np.arange(n)
    drop = np.where(stay | enter, -1, k2)
    drop[first] = np.maximum(drop[first], 2 * first - 1)  # each track starts off the path
    last_enter = np.maximum.accumulate(np.where(enter, k2, -1)) if n else np.zeros(0, np.int64)
    last_drop = np.maximum.accumulate(drop) if n else np.zeros(0, np.int64)
    return (last_enter > last_drop) & (last_enter >= 0), s, d


class PathTracker:
    """Online assignment of one object to one path: :meth:`update` per sample, in time order.

    Gives exactly the results of :func:`assign_along_track` on the same samples.  Call :meth:`reset`
    when the object's history is broken (e.g. a long gap).
    """

    __slots__ = ("path", "params", "on")

    def __init__(self, path: ReferencePath, params: AssignmentParams | None = None, **overrides: float) -> None:
        """Tracker of ``path``; ``params`` / keyword overrides as in :func:`assign_along_track`."""
        self.path = path
        self.params = _params(params, overrides)
        self.on = False

    def update(self, x: float, y: float, heading: float) -> tuple[bool, float, float]:
        """``(on, s, d)`` for the next sample."""
        enter, stay, s, d = assignment_conditions(self.path, np.array([[x, y]], dtype=float),
                                                  np.array([heading], float), self.params)
        self.on = bool(enter[0] or (self.on and stay[0]))
        return self.on, float(s[0]), float(d[0])

    def reset(self) -> None:
        """Forget the state (the next sample must meet the entry tolerances)."""
        self.on = False
