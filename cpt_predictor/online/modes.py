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


def pair_modes(path: ReferencePath, s_pass: np.ndarray, s_yield: np.ndarray, p_pass: float,
               dt: float) -> list[Mode]:
    """The pass and yield modes of one pair (``s_*``: (N,) arc lengths on ``path``, the zone's merging path).

    A mode whose trajectory is not finite (the solver failed for that pair) is left out.
    """
    out = []
    for decision, s, p in (("pass", s_pass, p_pass), ("yield", s_yield, 1.0 - p_pass)):
        s = np.asarray(s, dtype=float)
        if s.size == 0 or not np.all(np.isfinite(s)) or not np.isfinite(p):
            continue
        xy = path.point_at(s)
        out.append(Mode(decision, float(p), float(dt), tuple(s.tolist()), tuple(xy[:, 0].tolist()),
                        tuple(xy[:, 1].tolist()), tuple(np.asarray(path.heading_at(s), dtype=float).tolist())))
    return out
