"""The warm-start state of the predictor core: each pair's solutions of its last frame.

Each pair-frame solves three small optimisations (:data:`cpt_predictor.utility.trajectories.PROBLEMS`).
Consecutive frames of a pair are one model step apart and almost the same problems, so each starts from
its own solution of the pair's previous frame, shifted one step
(:func:`cpt_predictor.utility.solver.shifted_start`).  :class:`SolverMemory` keeps those solutions per pair
(zone, target, interacting vehicle) and decides, per pair-frame, warm or cold by one rule that the node
and ``cpt-predictor predict`` share, so that the two stay equal:

* **warm** iff the pair was predicted at the previous frame of the stream (``previous_t_ms``: the frame
  the node processed before this one; offline, the track file's previous timestamp) and that frame is
  at most :data:`~cpt_predictor.utility.trajectories.MAX_WARM_STEPS` model steps back;
* **cold** otherwise: a new pair, one that was absent from the previous frame (or whose frame was
  dropped), after a reset, after the model changed; and, decided per problem by the solver, where the
  pair's inputs jumped (T more than 1 m / 2 m/s from where its previous solution put it now), where the
  shifted start is not strictly feasible, or where the warm start does not converge
  (:func:`cpt_predictor.utility.trajectories.pair_utilities`, :func:`cpt_predictor.utility.solver.solve_batch`).

The state is a pure function of the pair-frames given, in order: feed the same frames and get the same
numbers, frame by frame (the node) or a pair's frames at a time in any grouping of pairs
(:mod:`cpt_predictor.online.offline`), because every problem is solved on its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cpt_predictor.formats.prediction_rows import PairKey
from cpt_predictor.model.model_file import ModelFile, UtilityModel
from cpt_predictor.pair.pair_model import (
    PairInputs,
    PairPrediction,
    PairWindows,
    pair_inputs_warm,
    predict_from_inputs,
)

if TYPE_CHECKING:  # the solver (numba) is imported where a pair is solved: not by predict's parent process
    from cpt_predictor.utility.trajectories import ProblemSolutions, WarmStart

#: A pair's identity across frames.
PairId = tuple[str, str, str]


def pair_id(key: PairKey) -> PairId:
    """(zone, target, interacting vehicle) of a prediction row."""
    return key.zone_id, key.target_id, key.interacting_id


def _per_problem() -> np.ndarray:
    """A zero count per problem of :data:`~cpt_predictor.utility.trajectories.PROBLEMS`."""
    from cpt_predictor.utility.trajectories import PROBLEMS

    return np.zeros(len(PROBLEMS), dtype=np.int64)


@dataclass
class SolverStats:
    """Counts of the problems solved through a :class:`SolverMemory` (per problem of :data:`PROBLEMS`)."""

    pair_frames: int = 0
    warm_pair_frames: int = 0
    problems: np.ndarray = field(default_factory=_per_problem)
    warm: np.ndarray = field(default_factory=_per_problem)
    iterations: np.ndarray = field(default_factory=_per_problem)

    def add(self, solutions: ProblemSolutions, warm_rows: np.ndarray) -> None:
        """Count one batch's solutions (``warm_rows``: the rows that had a previous solution)."""
        solved = np.isfinite(solutions.x).all(axis=2)
        self.pair_frames += len(solutions)
        self.warm_pair_frames += int(np.count_nonzero(warm_rows))
        self.problems += solved.sum(axis=0)
        self.warm += (solutions.warm & solved).sum(axis=0)
        self.iterations += np.where(solved, solutions.iterations, 0).sum(axis=0)

    def merge(self, other: SolverStats) -> None:
        """Add another's counts."""
        self.pair_frames += other.pair_frames
        self.warm_pair_frames += other.warm_pair_frames
        self.problems += other.problems
        self.warm += other.warm
        self.iterations += other.iterations

    def iterations_per_problem(self) -> float:
        """Mean Newton iterations per problem solved (a deduplicated passing problem counts 0)."""
        return float(self.iterations.sum() / max(int(self.problems.sum()), 1))

    def iterations_per_pair_frame(self) -> float:
        """Mean Newton iterations per pair-frame (its three problems)."""
        return float(self.iterations.sum() / max(self.pair_frames, 1))


#: The stamp of a row without a previous solution (equal to no stream's previous frame).
NO_ENTRY_MS = np.iinfo(np.int64).min


def shifted_warm_start(t_ms: np.ndarray, entry_t_ms: np.ndarray, previous_t_ms: np.ndarray,
                       solutions: ProblemSolutions | None, source_rows: np.ndarray, utility: UtilityModel) -> WarmStart:
    """The warm start of each row by the module's rule: warm from row ``source_rows[i]`` of ``solutions`` (solved
    at ``entry_t_ms[i]``; :data:`NO_ENTRY_MS`: none) iff that is the stream's previous frame ``previous_t_ms[i]``
    and not after ``t_ms[i]``, shifted by the steps between them; cold otherwise (all cold without solutions).
    The one rule of the node's :class:`SolverMemory` and of ``predict``'s tasks (:mod:`.offline`)."""
    from cpt_predictor.utility.trajectories import WarmStart

    n, step_ms = int(utility.horizon), float(utility.dt) * 1000.0
    start = WarmStart.cold(len(t_ms), n)
    if solutions is None:
        return start
    k = np.round((t_ms - entry_t_ms) / step_ms).astype(np.int64)
    rows = np.flatnonzero((entry_t_ms == previous_t_ms) & (entry_t_ms != NO_ENTRY_MS) & (k >= 0))
    start.steps[rows] = k[rows]
    for name in ("s_hist", "x", "multipliers", "warm", "iterations"):
        getattr(start.previous, name)[rows] = getattr(solutions, name)[source_rows[rows]]
    return start


class SolverMemory:
    """Per pair: its solution of the previous frame it was predicted in (see the module docstring)."""

    def __init__(self) -> None:
        """An empty memory: every pair starts cold."""
        self._rows: dict[PairId, tuple[int, int]] = {}  # per pair: (its frame's stamp, its row in _solutions)
        self._solutions: ProblemSolutions | None = None  # the last frame's
        self._utility: UtilityModel | None = None
        self.stats = SolverStats()

    def __len__(self) -> int:
        """Pairs remembered."""
        return len(self._rows)

    def clear(self) -> None:
        """Forget every pair (a reset: the next frame starts cold)."""
        self._rows.clear()
        self._solutions = None

    def warm_start(self, keys: Sequence[PairKey], previous_t_ms: int | Sequence[int] | np.ndarray,
                   utility: UtilityModel) -> WarmStart:
        """The warm start of each row of ``keys`` (``previous_t_ms``: the stream's previous frame, per row or one)."""
        B = len(keys)
        entries = [self._rows.get(pair_id(key), (NO_ENTRY_MS, 0)) for key in keys]
        entry_t = np.array([e[0] for e in entries], dtype=np.int64).reshape(B)
        source = np.array([e[1] for e in entries], dtype=np.int64).reshape(B)
        t = np.array([key.t_ms for key in keys], dtype=np.int64).reshape(B)
        prev_t = np.broadcast_to(np.asarray(previous_t_ms, dtype=np.int64), (B,))
        return shifted_warm_start(t, entry_t, prev_t, self._solutions, source, utility)

    def inputs(self, keys: Sequence[PairKey], windows: PairWindows, utility: UtilityModel,
               previous_t_ms: int | Sequence[int] | np.ndarray) -> PairInputs:
        """:func:`~cpt_predictor.pair.pair_model.pair_inputs` of one frame's pairs, warm where the rule says so.

        The memory then keeps this frame's pairs only: a pair absent from a frame starts cold when it comes back.
        """
        if utility is not self._utility:
            self.clear()  # solutions of another model are no start
            self._utility = utility
        warm = self.warm_start(keys, previous_t_ms, utility)
        inputs, solutions = pair_inputs_warm(windows, utility, warm)
        self.stats.add(solutions, warm.steps >= 0)
        self._rows = {pair_id(key): (int(key.t_ms), i) for i, key in enumerate(keys)}
        self._solutions = solutions
        return inputs


class StreamPredictor:
    """The predictions of one stream's frames, in stamp order, warm-started: the state the node and ``predict`` keep.

    :meth:`predict` is called for every frame of the stream, with or without pairs: a frame is the previous
    frame of the next (the warm-start rule of the module docstring), and a frame without pairs ends every run.
    """

    def __init__(self) -> None:
        """A stream that has not started: its first pairs start cold."""
        self.memory = SolverMemory()
        self.previous_t_ms: int | None = None

    def reset(self) -> None:
        """Start over (every pair cold)."""
        self.memory.clear()
        self.previous_t_ms = None

    def predict(self, t_ms: int, keys: Sequence[PairKey], windows: PairWindows | None, model: ModelFile
                ) -> PairPrediction | None:
        """The predictions of frame ``t_ms``'s pairs (None: it has none)."""
        previous = -1 if self.previous_t_ms is None else self.previous_t_ms
        self.previous_t_ms = int(t_ms)
        if windows is None or not keys:
            self.memory.clear()
            return None
        inputs = self.memory.inputs(keys, windows, model.utility, previous)
        return predict_from_inputs(inputs, model.cpt, model.interaction, model.route)
