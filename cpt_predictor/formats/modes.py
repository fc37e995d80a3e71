"""A pair's two predicted modes in the map: the target's passing and yielding trajectories with their probabilities.

The utilities solve the target's optimal trajectory for each decision along its reference path
(:class:`~cpt_predictor.pair.pair_model.PairPrediction` ``s_pass`` / ``s_yield``: arc length s at
steps k = 1..N, ``dt`` apart); here they become map positions on the zone's merging path, with the
path's heading, and each mode gets its decision's probability (``p_pass`` / ``p_yield``).  No ROS:
the node turns :class:`Mode` into JSON (document version 2), ``cpt_predictor_msgs/PredictedMode``,
Autoware's ``PredictedPath`` and RViz line strips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cpt_predictor.scene.reference_path import ReferencePath


@dataclass(frozen=True)
class Mode:
    """One decision's predicted trajectory of the target (map frame; step ``dt`` s, first step at t + dt)."""

    decision: str
    probability: float
    dt: float
    s: tuple[float, ...]
    x: tuple[float, ...]
    y: tuple[float, ...]
    heading: tuple[float, ...]

    def document(self) -> dict[str, object]:
        """The mode as the predictions document (version 2) writes it."""
        return {"decision": self.decision, "probability": self.probability, "dt": self.dt,
                "x": list(self.x), "y": list(self.y), "s": list(self.s)}


#: Decimals of the published positions and arc lengths (1 mm) and headings (1e-4 rad): far below what a
#: trajectory forecast resolves, and a third of the JSON text of full precision.
POSITION_DECIMALS, HEADING_DECIMALS = 3, 4


def frame_modes(paths: dict[str, ReferencePath], zone_ids: list[str], s_pass: np.ndarray, s_yield: np.ndarray,
                p_pass: np.ndarray, p_yield: np.ndarray, dt: float) -> list[list[Mode]]:
    """The pass and yield modes of every pair of a frame (``s_*``: (P, N) arc lengths on each pair's merging
    path ``paths[zone_ids[i]]``), mapped a zone at a time.

    A mode whose trajectory is not finite (the solver failed for that pair) is left out; a pair of a
    zone without a path gets none.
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
        xy = np.round(path.point_at(np.where(np.isfinite(s), s, 0.0)), POSITION_DECIMALS)
        heading = np.round(np.asarray(path.heading_at(np.where(np.isfinite(s), s, 0.0)), dtype=float),
                           HEADING_DECIMALS)
        s_r = np.round(s, POSITION_DECIMALS)
        n = len(idx)
        for j, i in enumerate(idx):
            for decision, row, p in (("pass", j, p_pass[i]), ("yield", n + j, p_yield[i])):
                if ok[row] and np.isfinite(p):
                    out[i].append(Mode(decision, float(p), float(dt), tuple(s_r[row].tolist()),
                                       tuple(xy[row, :, 0].tolist()), tuple(xy[row, :, 1].tolist()),
                                       tuple(heading[row].tolist())))
    return out
