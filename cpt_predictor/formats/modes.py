"""A pair's two predicted modes in the map: the target's passing and yielding trajectories with their probabilities.

The modes are forecasts (:mod:`cpt_predictor.forecast.driver_model`): each decision's driver model rolled
out from the target's present state, arc length s along its merging path at steps k = 1..n, ``step``
seconds apart, for a horizon of the caller's choosing (:class:`ModeOutput`: the node's ``mode_horizon_s``
/ ``mode_step_s``, ``predict --mode-horizon`` / ``--mode-step``).  Here they become map positions on the
zone's merging path extended past its end along the map's lanes (:func:`forecast_paths`: a zone's path
stops 20 m past the conflict point; a 15 s mode goes on for 100 m and more), with the path's heading,
and each mode gets its decision's probability (``p_pass`` / ``p_yield``).  No ROS: the node turns
:class:`Mode` into JSON (document version 2), ``cpt_predictor_msgs/PredictedMode``, Autoware's
``PredictedPath`` and RViz line strips.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from cpt_predictor.scene.reference_path import ReferencePath, wrap_angle

if TYPE_CHECKING:
    from cpt_predictor.model.model_file import ModelFile
    from cpt_predictor.pair.pair_model import PairWindows

#: How far (m) past a zone's conflict point :func:`forecast_paths` extends its merging path: 15 s at 15 m/s.
FORECAST_PATH_LENGTH_M = 225.0
#: Gaussian smoothing (m along the path) of the lanes' centrelines the extension follows: the INTERACTION rings'
#: centrelines are polygons that kink by up to 1.9 rad between 0.5 m segments where lanelets join.
FORECAST_PATH_SMOOTHING_M = 4.0
#: Time constant (s) with which a target's present lateral offset from its path decays along its modes: on
#: FT 000-029, mapping the observed s with the offset so decayed misses 25.8 % at 3 s by INTERACTION's rule
#: (held: 27.4 %, 2 s: 26.2 %; on the centreline 28.0 %), and errs 0.28 m at 1 s (centreline: 0.45 m).
LATERAL_DECAY_S = 5.0
#: Length (m) over which the extension's offset from the zone path's end is blended out.
JOIN_BLEND_M = 5.0
#: Longest mode horizon (s) and fewest / most steps a :class:`ModeOutput` accepts.
MAX_MODE_HORIZON_S = 30.0
MAX_MODE_STEPS = 300


@dataclass(frozen=True)
class ModeOutput:
    """The published modes' horizon and step (s): ``steps`` = horizon / step points, the first one step ahead.

    Default: Autoware's predictor's 15 s at 0.5 s (``map_based_prediction``'s ``prediction_time_horizon``
    and ``prediction_sampling_delta_time``).
    """

    horizon_s: float = 15.0
    step_s: float = 0.5

    def __post_init__(self) -> None:
        """Reject a horizon outside (0, 30] s, a step outside (0, horizon], or a horizon not a whole number of steps."""
        h, dt = float(self.horizon_s), float(self.step_s)
        if not (math.isfinite(h) and 0.0 < h <= MAX_MODE_HORIZON_S):
            raise ValueError(f"mode horizon {self.horizon_s!r} s is outside (0, {MAX_MODE_HORIZON_S:g}]")
        if not (math.isfinite(dt) and 0.0 < dt <= h):
            raise ValueError(f"mode step {self.step_s!r} s is outside (0, horizon {h:g}]")
        n = round(h / dt)
        if abs(n * dt - h) > 1e-6 * max(1.0, h) or n > MAX_MODE_STEPS:
            raise ValueError(f"mode horizon {h:g} s must be a whole number (at most {MAX_MODE_STEPS}) of steps of "
                             f"{dt:g} s")

    @property
    def steps(self) -> int:
        """Points per mode."""
        return int(round(self.horizon_s / self.step_s))


def _values(a: Any) -> np.ndarray:
    """``a`` as a read-only (N,) float64 array (``a`` itself if it is one)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 1 and not a.flags.writeable:
        return a
    out = np.array(a, dtype=float).reshape(-1)
    out.flags.writeable = False
    return out


class _ModeFields(NamedTuple):
    decision: str
    probability: float
    dt: float
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray


class Mode(_ModeFields):
    """One decision's predicted trajectory of the target (map frame; step ``dt`` s, first step at t + dt).

    ``s``, ``x``, ``y``, ``heading``: (N,) read-only float64 arrays (any sequence of numbers given becomes one).
    :func:`frame_modes` makes a frame's modes as views of each zone's arrays, without a copy or a Python float
    per number, and the writers take the arrays as they are: a mode is an immutable named tuple, made by
    ``tuple.__new__`` there (a dataclass's ``__init__`` was a third of the mapping's time at 123 pairs).  Two
    modes are equal when their decision, probability, step and every number are.
    """

    __slots__ = ()

    def __new__(cls, decision: str, probability: float, dt: float, s: Any, x: Any, y: Any, heading: Any) -> Mode:
        """A mode; the per-step values become read-only float64 arrays."""
        return super().__new__(cls, decision, probability, dt, _values(s), _values(x), _values(y), _values(heading))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Mode):
            return NotImplemented
        return (self[:3] == other[:3]) and all(np.array_equal(a, b) for a, b in zip(self[3:], other[3:], strict=True))

    def __ne__(self, other: object) -> bool:
        equal = self.__eq__(other)
        return equal if equal is NotImplemented else not equal

    __hash__ = None  # type: ignore[assignment]  (arrays: not hashable)

    def document(self) -> dict[str, object]:
        """The mode as the predictions document (version 2) writes it."""
        return {"decision": self.decision, "probability": self.probability, "dt": self.dt,
                "x": self.x.tolist(), "y": self.y.tolist(), "s": self.s.tolist()}


_new_mode = tuple.__new__  # Mode's fields as they are (frame_modes' arrays are read-only float64 already)


#: Decimals of the published positions and arc lengths (1 mm) and headings (1e-4 rad): far below what a
#: trajectory forecast resolves, and a third of the JSON text of full precision.
POSITION_DECIMALS, HEADING_DECIMALS = 3, 4


@dataclass(frozen=True)
class FrameModes:
    """A batch's two modes along each pair's merging path: ``s_pass`` / ``s_yield`` (P, n) at k * ``step_s``,
    k = 1..n, and each target's present lateral offset from its path (``d_now`` (P,); None: on the path)."""

    s_pass: np.ndarray
    s_yield: np.ndarray
    step_s: float
    d_now: np.ndarray | None = None


def forecast_modes(windows: PairWindows, model: ModelFile, output: ModeOutput, paths: dict[str, ReferencePath],
                   zone_ids: list[str], xy_now: np.ndarray | None = None) -> FrameModes:
    """The modes the node publishes for a batch of pairs: the forecasts of ``model``'s mode drivers
    (:func:`cpt_predictor.forecast.driver_model.window_modes`) from the pairs' windows, at ``output``'s step and
    horizon, and each target's lateral offset at its present position ``xy_now`` (P, 2) from its path."""
    from cpt_predictor.forecast.driver_model import window_modes
    from cpt_predictor.model.model_file import mode_parameters

    s_pass, s_yield = window_modes(windows.s_T, windows.v_T, windows.s_I, windows.v_I, float(model.utility.dt),
                                   mode_parameters(model), float(output.step_s), output.steps)
    d_now = None if xy_now is None else lateral_offsets(paths, zone_ids, xy_now, windows.s_T[:, -1])
    return FrameModes(s_pass, s_yield, float(output.step_s), d_now)


_HEADING_TABLES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def path_heading(path: ReferencePath, s: np.ndarray) -> np.ndarray:
    """:meth:`ReferencePath.heading_at` with the path's unwrapped segment headings computed once per path."""
    table = _HEADING_TABLES.get(path)
    if table is None:
        mids = path.arclength[:-1] + 0.5 * np.diff(path.arclength)
        seg = np.diff(path.xy, axis=0)
        table = _HEADING_TABLES[path] = (mids, np.unwrap(np.arctan2(seg[:, 1], seg[:, 0])))
    a = np.asarray(s, dtype=float) + path.s_origin
    return wrap_angle(np.interp(a, table[0], table[1]))


def lateral_offsets(paths: dict[str, ReferencePath], zone_ids: list[str] | np.ndarray, xy: np.ndarray,
                    s_now: np.ndarray) -> np.ndarray:
    """(P,) each target's signed lateral offset d (m, left positive) from its zone's path: its present position
    ``xy`` (P, 2) against the path's point and heading at its present arc length ``s_now`` (P,) (the foot of
    its projection, so no search); NaN for a zone without a path or a position that is not finite."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    s_now = np.asarray(s_now, dtype=float).reshape(-1)
    out = np.full(len(xy), np.nan)
    zones = np.asarray(zone_ids, dtype=str)
    for zone in np.unique(zones):
        path = paths.get(str(zone))
        if path is not None:
            rows = np.flatnonzero(zones == zone)
            foot = path.point_at(s_now[rows])
            h = path_heading(path, s_now[rows])
            out[rows] = -(xy[rows, 0] - foot[:, 0]) * np.sin(h) + (xy[rows, 1] - foot[:, 1]) * np.cos(h)
    return out


def mode_points(path: ReferencePath, s: np.ndarray, d_now: np.ndarray | None, dt: float) -> np.ndarray:
    """(..., N, 2) the map points of modes ``s`` (..., N) on ``path``: T's present lateral offset ``d_now`` (...)
    decays as exp(-t / :data:`LATERAL_DECAY_S`) along them (none: on the path's centreline)."""
    s = np.where(np.isfinite(s), s, 0.0)
    if d_now is None:
        return path.point_at(s)
    t = np.arange(1, s.shape[-1] + 1) * float(dt)
    d = np.where(np.isfinite(d_now), d_now, 0.0)[..., None] * np.exp(-t / LATERAL_DECAY_S)
    return path.cartesian(s, d)


def frame_modes(paths: dict[str, ReferencePath], zone_ids: list[str], s_pass: np.ndarray, s_yield: np.ndarray,
                p_pass: np.ndarray, p_yield: np.ndarray, dt: float, d_now: np.ndarray | None = None
                ) -> list[list[Mode]]:
    """The pass and yield modes of every pair of a frame (``s_*``: (P, N) arc lengths on each pair's merging
    path ``paths[zone_ids[i]]``), mapped a zone at a time.

    ``d_now`` (P,): each target's present lateral offset from its path (:func:`lateral_offsets`), carried
    along its modes (:func:`mode_points`); None: the modes lie on the paths.  A mode whose trajectory is not
    finite is left out; a pair of a zone without a path gets none.
    """
    s_pass, s_yield = np.asarray(s_pass, dtype=float), np.asarray(s_yield, dtype=float)
    p_pass, p_yield = np.asarray(p_pass, dtype=float), np.asarray(p_yield, dtype=float)
    out: list[list[Mode]] = [[] for _ in zone_ids]
    if s_pass.ndim != 2 or s_pass.shape[1] == 0:
        return out
    by_zone: dict[str, list[int]] = {}
    for i, z in enumerate(zone_ids):
        by_zone.setdefault(z, []).append(i)
    for zone, idx in by_zone.items():
        path = paths.get(zone)
        if path is None:
            continue
        s = np.concatenate([s_pass[idx], s_yield[idx]])  # (2 n, N): the pass modes, then the yield modes
        ok = np.isfinite(s).all(axis=1)
        d = None if d_now is None else np.concatenate([np.asarray(d_now, dtype=float)[idx]] * 2)
        xy = np.round(mode_points(path, s, d, dt), POSITION_DECIMALS)
        heading = np.round(path_heading(path, np.where(np.isfinite(s), s, 0.0)), HEADING_DECIMALS)
        # a zone's modes are rows of its four (2 n, N) arrays, contiguous and read-only: each Mode holds views
        arrays = [np.round(s, POSITION_DECIMALS), np.ascontiguousarray(xy[..., 0]), np.ascontiguousarray(xy[..., 1]),
                  heading]
        for a in arrays:
            a.flags.writeable = False
        s_z, x_z, y_z, h_z = arrays
        ok_l = ok.tolist()
        n = len(idx)
        step = float(dt)
        for j, (i, pp, py) in enumerate(zip(idx, p_pass[idx].tolist(), p_yield[idx].tolist(), strict=True)):
            for decision, row, p in (("pass", j, pp), ("yield", n + j, py)):
                if ok_l[row] and math.isfinite(p):
                    out[i].append(_new_mode(Mode, (decision, p, step, s_z[row], x_z[row], y_z[row], h_z[row])))
    return out


def forecast_paths(zones: Iterable, lanelet_map=None, length_m: float = FORECAST_PATH_LENGTH_M
                   ) -> dict[str, ReferencePath]:
    """Per zone id: its merging path, extended along the map's lanes to ``length_m`` past the conflict point.

    The extension follows the routing graph from the path's last lanelet (greedy: a lane on a roundabout's
    ring keeps to the ring, else the smallest heading change; :meth:`LaneletTopology.forward_chain
    <cpt_predictor.scene.lanelet_paths.LaneletTopology.forward_chain>`): the path T drives on unless it
    turns off, which the modes do not predict.  The part up to the zone path's end is that path itself (the
    same s, so the extension changes no position before it).  Without a map, or a path without lanelets,
    the path is kept as it is (positions past its end go straight on along its last segment).
    """
    zones = list(zones)
    out = {str(z.id): z.path("merging") for z in zones}
    if lanelet_map is None:
        return out
    from cpt_predictor.scene.lanelet_paths import LaneletTopology, centerline_xy
    from cpt_predictor.scene.polylines import smooth_polyline

    topo = None
    for z in zones:
        path = z.path("merging")
        short = length_m - path.s_end
        if not path.lanelet_ids or short <= 0:
            continue
        if topo is None:
            topo = LaneletTopology(lanelet_map)
        try:
            last = lanelet_map.laneletLayer[path.lanelet_ids[-1]]
        except (KeyError, RuntimeError, IndexError):
            continue
        ahead = [last, *topo.forward_chain(last, short + topo.length(last), exclude=path.lanelet_ids[:-1])]
        tail = ReferencePath(smooth_polyline(_thinned(np.concatenate([centerline_xy(ll) for ll in ahead])),
                                             FORECAST_PATH_SMOOTHING_M))
        s_join, _ = tail.frenet(path.xy[-1])
        keep = tail.arclength > float(s_join) + 0.5  # the lanes' centreline from just past the path's end
        if not keep.any():
            continue
        # the smoothed lanes pass the path's end within a few decimetres: blend that offset out over 5 m
        u = tail.arclength[keep] - float(s_join)
        offset = path.xy[-1] - tail.point_at(float(s_join) - tail.s_origin)
        ext = np.concatenate([path.xy, tail.xy[keep] + np.clip(1.0 - u / JOIN_BLEND_M, 0.0, 1.0)[:, None] * offset])
        out[str(z.id)] = ReferencePath(ext, s_origin=path.s_origin, name=f"{path.name} (forecast)",
                                       lanelet_ids=(*path.lanelet_ids, *(ll.id for ll in ahead[1:])))
    return out


def _thinned(xy: np.ndarray, min_spacing: float = 0.5) -> np.ndarray:
    """The polyline's vertices at least ``min_spacing`` (m) from the last one kept (lanelets' shared end points
    stand a few millimetres apart: the tiny segment between them has any heading)."""
    keep = [0]
    for i in range(1, len(xy)):
        if np.linalg.norm(xy[i] - xy[keep[-1]]) >= min_spacing:
            keep.append(i)
    if keep[-1] != len(xy) - 1:
        keep[-1] = len(xy) - 1
    return xy[keep]
