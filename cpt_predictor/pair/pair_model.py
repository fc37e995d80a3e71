"""The CPT pass/yield prediction of a pair from its trailing history window.

This is the one function chain shared by the node, ``cpt-predictor predict``, the trainer and
the evaluation, so that the same input gives the same numbers online and offline:

    PairWindows --pair_inputs()--> PairInputs --predict_from_inputs()--> PairPrediction

``pair_inputs`` does the expensive, CPT-independent part (the three best-achievable utilities of
Assumption 2 by trajectory optimisation, the TTCs and p_Iy); ``predict_from_inputs`` applies the
CPT decision model (eqs. decision_making_formulation_1/2, soft-max-1) and is cheap, so the
trainer evaluates it thousands of times on fixed inputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from cpt_predictor.model.decision import (
    CptParameters,
    InteractionParameters,
    Weighting,
    ZoneTimes,
    belief_log_odds,
    conditional_p_pass,
    decide,
    decide_outcomes,
    decision_temperature,
    inertia_bonus,
    interactive_outcome_utilities,
    outcome_value_range,
    prob_interacting_yields,
    time_to_conflict,
    ttc_yield_constant,
)
from cpt_predictor.model.model_file import ModelFile, UtilityModel
from cpt_predictor.model.prospect import FloatArray, expit
from cpt_predictor.model.route import CUE_COLUMNS, MAX_EXITS, RouteParameters, exit_probability, fold_route

if TYPE_CHECKING:  # the solver (numba) is imported where a pair is solved, not with this module
    from cpt_predictor.utility.trajectories import ProblemSolutions, WarmStart

_Batch = TypeVar("_Batch", bound="PairBatch")


class PairBatch:
    """``subset`` / ``concat`` of a dataclass whose fields are arrays with one row per pair."""

    def subset(self: _Batch, index: np.ndarray | slice) -> _Batch:
        """The pairs selected by ``index`` (indices, a boolean mask or a slice), in that order."""
        return type(self)(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @classmethod
    def concat(cls: type[_Batch], parts: Sequence[_Batch]) -> _Batch:
        """The pairs of several batches, in order (at least one batch)."""
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)})


@dataclass(frozen=True)
class PairWindows(PairBatch):
    """Trailing history of B pairs, W samples each at the model's dt, oldest first.

    ``s_*`` are Frenet coordinates relative to the conflict point (negative before it),
    ``v_*`` speeds along the path, ``stop_line_s`` the target's stop line (nan: none).  ``exit_gap``
    (B, :data:`~cpt_predictor.model.route.MAX_EXITS`) and ``exit_cues`` (B, 3): I against the exits of its
    path ahead (:func:`cpt_predictor.scene.routes.route_features`; left out: no exits, inf and NaN).
    """

    s_T: FloatArray
    v_T: FloatArray
    s_I: FloatArray
    v_I: FloatArray
    stop_line_s: FloatArray
    exit_gap: FloatArray | None = None
    exit_cues: FloatArray | None = None

    def __post_init__(self) -> None:
        """Coerce to 2-D float arrays of one shape; reject anything else."""
        arrs = {name: np.atleast_1d(np.asarray(getattr(self, name), dtype=float)) for name in _WINDOW_FIELDS}
        for name in _SERIES_FIELDS:
            a = arrs[name]
            if a.ndim == 1:
                a = a[None, :]
                arrs[name] = a
        shape = arrs["s_T"].shape
        for name in _SERIES_FIELDS[1:]:
            if arrs[name].shape != shape:
                raise ValueError(f"PairWindows.{name} has shape {arrs[name].shape}, expected {shape} like s_T")
        if shape[-1] < 3:
            raise ValueError(f"a window needs at least 3 samples for backward differences, got {shape[-1]}")
        arrs["stop_line_s"] = np.broadcast_to(arrs["stop_line_s"], shape[:1]).copy()
        arrs["exit_gap"], arrs["exit_cues"] = exit_columns(self.exit_gap, self.exit_cues, shape[0])
        setattr_ = object.__setattr__
        for name, a in arrs.items():
            setattr_(self, name, a)

    def __len__(self) -> int:
        """Number of pairs."""
        return self.s_T.shape[0]



#: The fields of :class:`PairWindows`: the four series (B, W), then the stop lines (B,).
_SERIES_FIELDS = ("s_T", "v_T", "s_I", "v_I")
_WINDOW_FIELDS = (*_SERIES_FIELDS, "stop_line_s")


def exit_columns(exit_gap: ArrayLike | None, exit_cues: ArrayLike | None, n: int) -> tuple[FloatArray, FloatArray]:
    """(exit_gap (n, MAX_EXITS), exit_cues (n, 3)) as float arrays; None: no exits (inf gaps, NaN cues)."""
    gap = np.full((n, MAX_EXITS), np.inf) if exit_gap is None else np.asarray(exit_gap, dtype=float).reshape(n, -1)
    cues = (np.full((n, len(CUE_COLUMNS)), np.nan) if exit_cues is None
            else np.asarray(exit_cues, dtype=float).reshape(n, len(CUE_COLUMNS)))
    if gap.shape[1] != MAX_EXITS:
        raise ValueError(f"exit_gap has {gap.shape[1]} columns, expected {MAX_EXITS}")
    return gap, cues


def speed_slope(v: FloatArray, dt: float) -> FloatArray:
    """(B,) the least-squares slope of each window's speeds (m/s^2): the acceleration over the window."""
    v = np.atleast_2d(np.asarray(v, dtype=float))
    t = (np.arange(v.shape[1]) - 0.5 * (v.shape[1] - 1)) * dt
    denom = float(np.sum(t * t))
    if denom <= 0:
        return np.zeros(v.shape[0])
    # column by column, not ``v @ t``: BLAS may round a row differently by the batch it is in, and a pair-frame
    # must give the same numbers in the node's frame as in predict's run (online == offline, bit for bit)
    acc = v[:, 0] * t[0]
    for k in range(1, v.shape[1]):
        acc = acc + v[:, k] * t[k]
    return acc / denom


@dataclass(frozen=True)
class PairInputs(PairBatch):
    """What the CPT decision needs of each pair, independent of the CPT parameters.

    The paper's model uses the first eight fields.  The interactive model (``utility.outcomes:
    interactive``) reads ``u_pass_yield`` as the free-driving optimum, ``u_pass_noyield`` as the
    commit-then-brake trajectory's utility and ``u_yield`` as the let-I-go-first optimum's, without
    their interaction terms, plus the optional fields below (NaN where not computed); its decision
    weights them (:func:`cpt_predictor.model.decision.interactive_outcome_utilities`).
    """

    u_pass_yield: FloatArray
    u_pass_noyield: FloatArray
    u_yield: FloatArray
    ttc_target: FloatArray
    ttc_interacting: FloatArray
    p_interacting_yields: FloatArray
    s_target: FloatArray
    s_interacting: FloatArray
    v_target: FloatArray | None = None
    v_interacting: FloatArray | None = None
    t_target: FloatArray | None = None
    t_interacting: FloatArray | None = None
    t_target_in: FloatArray | None = None
    t_target_out: FloatArray | None = None
    t_brake_in: FloatArray | None = None
    t_brake_out: FloatArray | None = None
    t_interacting_in: FloatArray | None = None
    t_interacting_out: FloatArray | None = None
    lookahead_s: FloatArray | None = None
    bound_s: FloatArray | None = None
    #: I's acceleration over the window (m/s^2, :func:`speed_slope`), the belief's cue that it slows
    a_interacting: FloatArray | None = None
    #: T's acceleration over the window (m/s^2): the state dependence of its choice
    a_target: FloatArray | None = None
    #: when T enters the conflict area proper along its passing / commit-then-brake trajectories
    t_target_conflict_in: FloatArray | None = None
    t_brake_conflict_in: FloatArray | None = None
    #: I against its path's exits (:class:`PairWindows`)
    exit_gap: FloatArray | None = None
    exit_cues: FloatArray | None = None
    #: (B, N) T's trajectories of the two decisions (:data:`MODE_FIELDS`, see :class:`PairPrediction`);
    #: (B, 0) where not computed
    s_pass: FloatArray | None = None
    s_yield: FloatArray | None = None

    def __post_init__(self) -> None:
        """Optional fields left out are NaN columns of the batch's length (modes: no steps)."""
        n = np.shape(self.u_yield)[0]
        for name in _OPTIONAL_INPUTS:
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, np.nan))
        for name in MODE_FIELDS:
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.empty((n, 0)))
        gap, cues = exit_columns(self.exit_gap, self.exit_cues, n)
        object.__setattr__(self, "exit_gap", gap)
        object.__setattr__(self, "exit_cues", cues)

    def zone_times(self) -> ZoneTimes:
        """When T and I enter and leave the conflict zone (the interactive model's inputs)."""
        return ZoneTimes(target_in=self.t_target_in, target_out=self.t_target_out, brake_in=self.t_brake_in,
                         brake_out=self.t_brake_out, interacting_in=self.t_interacting_in,
                         interacting_out=self.t_interacting_out, lookahead_s=self.lookahead_s,
                         target_conflict_in=self.t_target_conflict_in, brake_conflict_in=self.t_brake_conflict_in)

    def belief_log_odds(self, interaction: InteractionParameters) -> FloatArray:
        """logit(p_Iy) of the interactive model's belief: T's distance to its line, I's to the conflict point."""
        return belief_log_odds(self.t_target, self.t_interacting, self.bound_s - self.s_target, self.v_target,
                               -self.s_interacting, self.v_interacting, interaction, self.a_interacting)

    def exit_probability(self, route: RouteParameters | None) -> FloatArray:
        """q, the probability that I leaves its path before the conflict point (0 without a route model)."""
        return exit_probability(self.exit_gap, self.exit_cues, self.v_interacting, route)

    @property
    def valid(self) -> np.ndarray:
        """Pairs whose utilities could be computed (the others are NaN and must be dropped)."""
        return np.isfinite(self.u_pass_yield) & np.isfinite(self.u_pass_noyield) & np.isfinite(self.u_yield)



#: The fields of :class:`PairInputs` only the interactive model needs.
_ZONE_TIMES = ("t_target_in", "t_target_out", "t_brake_in", "t_brake_out", "t_interacting_in", "t_interacting_out")
_OPTIONAL_INPUTS = ("v_target", "v_interacting", "t_target", "t_interacting", *_ZONE_TIMES, "lookahead_s", "bound_s",
                    "a_interacting", "a_target", "t_target_conflict_in", "t_brake_conflict_in")
#: The two modes of a pair (:class:`PairPrediction`): T's arc length along its path on the decision's
#: trajectory, (B, N) per batch.  Not values of a row: no ``row()``, no CSV column, no document field.
MODE_FIELDS = ("s_pass", "s_yield")


@dataclass(frozen=True)
class PairPrediction(PairBatch):
    """The model's output per pair (the value columns of ``cpt-predictor predict`` are its first nine fields).

    ``p_pass_if_ego_yields`` / ``p_pass_if_ego_continues``: Pr(a_p) with the belief p_Iy fixed to 1 and to
    0 (the same prospects, utilities and CPT parameters; :func:`~cpt_predictor.model.decision.conditional_p_pass`):
    what T would do if I made its intention plain.  Computed for every pair; they are the conditional
    predictions an interaction-aware planner queries when I is the ego vehicle (docs/model.md,
    "Conditional predictions for the ego vehicle").  Not in the CSV of ``predict`` nor (yet) in the JSON
    document, whose columns are :data:`~cpt_predictor.formats.prediction_document.FLOAT_FIELDS`.

    The pair's two modes, ``s_pass`` and ``s_yield`` (:data:`MODE_FIELDS`), float arrays of shape (P, N):
    T's arc length s (m, the frame of ``s_target``: relative to the conflict point, negative before it)
    at steps k = 1..N after the prediction time, every :func:`mode_dt` seconds (the utility's dt; N its
    horizon).  They are the trajectories that define the model's pass and yield outcomes, kept from the
    solve (not recomputed):

    * ``paper`` model: ``s_pass`` is xi*_T,p, the free-driving passing optimum of u(xi_I,y, xi*_T,p)
      (``u_pass_yield``); ``s_yield`` is xi*_T,y, the optimum held behind T's bound over the whole
      horizon (``u_yield``; :mod:`cpt_predictor.utility.trajectories`).  The commit-then-brake trajectory
      of ``u_pass_noyield`` is the pass action's failure outcome, not a mode.
    * ``interactive`` model: ``s_pass`` is the same free-driving optimum (the "pass" outcome);
      ``s_yield`` is the let-I-go-first optimum, behind the bound until I has cleared the zone and free
      afterwards (:mod:`cpt_predictor.utility.outcomes`).

    Their probabilities are ``p_pass`` and ``p_yield``.  Not in :meth:`row` (one row of plain floats),
    the CSV of ``predict`` or the document rows; (P, 0) when built without them.
    """

    p_pass: FloatArray
    p_yield: FloatArray
    v_pass: FloatArray
    v_yield: FloatArray
    p_interacting_yields: FloatArray
    ttc_target: FloatArray
    ttc_interacting: FloatArray
    s_target: FloatArray
    s_interacting: FloatArray
    u_pass_yield: FloatArray
    u_pass_noyield: FloatArray
    u_yield: FloatArray
    p_pass_if_ego_yields: FloatArray
    p_pass_if_ego_continues: FloatArray
    #: q, the probability that I leaves its path before the conflict point (:mod:`cpt_predictor.model.route`;
    #: 0 without a route model)
    p_interacting_exits: FloatArray | None = None
    s_pass: FloatArray | None = None
    s_yield: FloatArray | None = None

    def __post_init__(self) -> None:
        """Modes left out have no steps: shape (P, 0); no exit probability: 0."""
        n = len(self)
        if self.p_interacting_exits is None:
            object.__setattr__(self, "p_interacting_exits", np.zeros(n))
        for name in MODE_FIELDS:
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.empty((n, 0)))

    def __len__(self) -> int:
        """Number of pairs."""
        return int(np.shape(self.p_pass)[0])

    def row(self, i: int) -> dict[str, float]:
        """Pair ``i`` as a dict of plain floats (every field but the modes)."""
        return {f.name: float(getattr(self, f.name)[i]) for f in fields(self) if f.name not in MODE_FIELDS}


def value_fields(prediction: PairPrediction) -> list[str]:
    """The per-pair value fields of a prediction, in order: every field but the modes (:data:`MODE_FIELDS`)."""
    return [f.name for f in fields(prediction) if f.name not in MODE_FIELDS]


def mode_dt(model: ModelFile | UtilityModel) -> float:
    """The step (s) of the modes ``s_pass`` / ``s_yield``: the utility's dt (step k is at k * dt after now)."""
    utility = model.utility if isinstance(model, ModelFile) else model
    return float(utility.dt)


def mode_times(model: ModelFile | UtilityModel) -> np.ndarray:
    """(N,) the times (s after the prediction) of the modes' steps k = 1..N."""
    utility = model.utility if isinstance(model, ModelFile) else model
    return np.arange(1, int(utility.horizon) + 1) * float(utility.dt)


def positions_from_speed(s: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
    """History positions rebuilt from speeds, anchored at the latest position: s_K - trapezoid of v backwards.

    Projected positions carry centimetre-level noise that backward differences amplify (the
    third difference, jerk, divides it by dt^3: ~50 m/s^3 at the 95th percentile on the FT
    recordings, against ~2 m/s^3 from this); the tracker's speeds are smooth.  The present
    position is kept as measured.
    """
    steps = 0.5 * (v[..., 1:] + v[..., :-1]) * dt
    back = np.concatenate([np.flip(np.cumsum(np.flip(steps, axis=-1), axis=-1), axis=-1),
                           np.zeros_like(s[..., :1])], axis=-1)
    return s[..., -1:] - back


def pair_inputs(windows: PairWindows, utility: UtilityModel) -> PairInputs:
    """Utilities (Assumption 2), TTCs (eq. TTC_cal) and p_Iy (eq. probability_approximation), every pair cold.

    TTCs use each vehicle's last position and speed; the utilities start from the target's
    history (positions rebuilt from its speeds, :func:`positions_from_speed`) and the
    interacting vehicle's last position and speed (its non-yielding trajectory keeps that
    speed, as in the paper's Fig. 6c).
    """
    return pair_inputs_warm(windows, utility)[0]


def pair_inputs_warm(windows: PairWindows, utility: UtilityModel, warm: WarmStart | None = None
                     ) -> tuple[PairInputs, ProblemSolutions]:
    """:func:`pair_inputs`, the optimisations started from ``warm`` (each pair's previous frame, see
    :func:`cpt_predictor.utility.trajectories.pair_utilities`), and their solutions (the next frame's warm start).

    A pair whose utilities fail has NaN inputs and NaN solutions (its next frame starts cold).
    """
    from cpt_predictor.utility.trajectories import ProblemSolutions
    s_T_now, s_I_now = windows.s_T[:, -1], windows.s_I[:, -1]
    ttc_T = time_to_conflict(s_T_now, windows.v_T[:, -1])
    ttc_I = time_to_conflict(s_I_now, windows.v_I[:, -1])
    s_hist = positions_from_speed(windows.s_T, windows.v_T, utility.dt)
    v_I_now = windows.v_I[:, -1]
    interactive = utility.outcomes == "interactive"
    names = _INTERACTIVE_COLUMNS if interactive else _PAPER_COLUMNS
    solve = _outcome_columns if interactive else _paper_columns
    try:
        cols, solutions = solve(s_hist, s_I_now, v_I_now, windows.stop_line_s, utility, warm)
    except (ValueError, np.linalg.LinAlgError, FloatingPointError):
        # One bad pair must not cost the others: solve pair by pair, NaN where a pair fails
        # (callers drop non-finite rows and count them).
        cols = {k: np.full(len(windows), np.nan) for k in names}
        cols.update({k: np.full((len(windows), int(utility.horizon)), np.nan) for k in MODE_FIELDS})
        parts = []
        for i in range(len(windows)):
            try:
                one, sol = solve(s_hist[i:i + 1], s_I_now[i:i + 1], v_I_now[i:i + 1], windows.stop_line_s[i:i + 1],
                                 utility, None if warm is None else warm.subset(slice(i, i + 1)))
            except (ValueError, np.linalg.LinAlgError, FloatingPointError):
                parts.append(ProblemSolutions.missing(1, int(utility.horizon)))
                continue
            parts.append(sol)
            for k in names:
                cols[k][i] = float(one[k][0])
            for k in MODE_FIELDS:
                cols[k][i] = one[k][0]
        solutions = (ProblemSolutions.concat(parts) if parts
                     else ProblemSolutions.missing(0, int(utility.horizon)))
    inputs = PairInputs(
        ttc_target=ttc_T,
        ttc_interacting=ttc_I,
        p_interacting_yields=prob_interacting_yields(ttc_T, ttc_I),
        s_target=s_T_now.copy(),
        s_interacting=s_I_now.copy(),
        v_target=windows.v_T[:, -1].copy(),
        v_interacting=v_I_now.copy(),
        a_interacting=speed_slope(windows.v_I, utility.dt),
        a_target=speed_slope(windows.v_T, utility.dt),
        exit_gap=windows.exit_gap.copy(),
        exit_cues=windows.exit_cues.copy(),
        **cols,
    )
    return inputs, solutions


_PAPER_COLUMNS = ("u_pass_yield", "u_pass_noyield", "u_yield")
_INTERACTIVE_COLUMNS = (*_PAPER_COLUMNS, "t_target", "t_interacting", *_ZONE_TIMES, "lookahead_s", "bound_s",
                        "t_target_conflict_in", "t_brake_conflict_in")


def _paper_columns(s_hist: FloatArray, s_I: FloatArray, v_I: FloatArray, stop_line_s: FloatArray,
                   utility: UtilityModel, warm: WarmStart | None = None
                   ) -> tuple[dict[str, FloatArray], ProblemSolutions]:
    """The paper's three Assumption-2 utilities (:func:`cpt_predictor.utility.pair_utilities`)."""
    from cpt_predictor.utility import pair_utilities

    u = pair_utilities(s_hist, s_I, v_I, stop_line_s, utility, return_trajectories=True, warm=warm)
    assert u.solutions is not None
    return {**{k: np.asarray(getattr(u, k), dtype=float) for k in _PAPER_COLUMNS},
            **_modes(u.pass_trajectory, u.yield_trajectory, len(u.u_yield), utility)}, u.solutions


def _modes(x_pass: FloatArray | None, x_yield: FloatArray | None, n: int, utility: UtilityModel
           ) -> dict[str, FloatArray]:
    """The two modes' columns (B, N) from the solver's trajectories (none computed for an empty batch)."""
    empty = np.empty((n, int(utility.horizon)))
    return {"s_pass": empty if x_pass is None else np.asarray(x_pass, dtype=float),
            "s_yield": empty if x_yield is None else np.asarray(x_yield, dtype=float)}


def _outcome_columns(s_hist: FloatArray, s_I: FloatArray, v_I: FloatArray, stop_line_s: FloatArray,
                     utility: UtilityModel, warm: WarmStart | None = None
                     ) -> tuple[dict[str, FloatArray], ProblemSolutions]:
    """The interactive model's outcome components (:func:`cpt_predictor.utility.outcomes.pair_outcomes`)."""
    from cpt_predictor.utility.outcomes import pair_outcomes

    o = pair_outcomes(s_hist, s_I, v_I, stop_line_s, utility, warm=warm)
    assert o.solutions is not None
    return {
        "u_pass_yield": o.u_pass, "u_pass_noyield": o.u_brake_path, "u_yield": o.u_yield_path,
        **{k: getattr(o, k) for k in ("t_target", "t_interacting", *_ZONE_TIMES, "t_target_conflict_in",
                                      "t_brake_conflict_in")},
        "lookahead_s": np.full(len(o.u_pass), o.lookahead_s),
        "bound_s": o.bound_s,
        **_modes(o.pass_trajectory, o.yield_trajectory, len(o.u_pass), utility),
    }, o.solutions


def predict_from_inputs(
    inputs: PairInputs, cpt: CptParameters, interaction: InteractionParameters | None = None,
    route: RouteParameters | None = None,
) -> PairPrediction:
    """Pr(a_p) of the CPT model on precomputed inputs (eqs. decision_making_formulation_1/2, soft-max-1).

    ``interaction`` None: the paper's model on its three utilities and the TTC p_Iy.  Otherwise the
    interactive model: the outcome utilities of :func:`~cpt_predictor.model.decision.interactive_outcome_utilities`,
    the learned belief p_Iy, and outcomes measured from the free-driving utility
    (:func:`~cpt_predictor.model.decision.decide_outcomes`); the prediction reports those outcome utilities.
    Both kinds also give Pr(a_p) with p_Iy fixed to 1 and 0 (``p_pass_if_ego_yields`` / ``_continues``:
    :func:`~cpt_predictor.model.decision.conditional_p_pass` on the same outcomes and V(a_y)).

    ``route``: the interacting vehicle's route model (:mod:`cpt_predictor.model.route`).  q, the probability
    that I leaves its path before the conflict point, is folded in (an I that leaves counts like one that
    yields): ``route.fold`` ``belief``, T's belief is q + (1 - q) p_Iy; ``outcome``, ``p_pass`` is Pr(T reaches
    the conflict point first) = q + (1 - q) Pr(a_p).  The conditional predictions take I's intention as given
    (the ego's route is its own), so q does not enter them.  None: q = 0 (the model as without routes).
    """
    q = inputs.exit_probability(route)
    if interaction is None:
        u_py, u_pny, u_y, p_iy = inputs.u_pass_yield, inputs.u_pass_noyield, inputs.u_yield, inputs.p_interacting_yields
        d = decide(u_py, u_pny, u_y, p_iy, cpt)
        if_yields, if_continues = conditional_p_pass(u_py, u_pny, d.v_yield, cpt)
    else:
        out = interactive_outcome_utilities(inputs.u_pass_yield, inputs.u_yield, inputs.u_pass_noyield,
                                            inputs.zone_times(), interaction)
        u_py, u_pny, u_y = out.pass_yield, out.pass_noyield, out.yield_
        p_iy = expit(inputs.belief_log_odds(interaction))
        if route is not None and route.fold == "belief":
            p_iy = fold_route(p_iy, q)
        bonus = inertia_bonus(inputs.a_target, interaction)
        d = decide_outcomes(u_py, u_pny, u_y, p_iy, cpt, reference=u_py, noise_stakes=interaction.noise_stakes,
                            pass_bonus=bonus, yield_bonus=ttc_yield_constant(inputs.ttc_target, interaction))
        temperature = decision_temperature(cpt, interaction.noise_stakes,
                                           outcome_value_range(u_py, u_pny, u_y, cpt, u_py)
                                           if interaction.noise_stakes else 0.0)
        # V(a_p) carries the state dependence: against V(a_y) less it, the conditionals compare the same
        # (V(a_y) keeps its TTC yield constant: it is T's own state, not I's intention)
        if_yields, if_continues = conditional_p_pass(u_py, u_pny, d.v_yield - bonus, cpt, reference=u_py,
                                                     weighting=Weighting.RANK_DEPENDENT, temperature=temperature)
    p_pass = fold_route(d.p_pass, q) if route is not None and (route.fold == "outcome" or interaction is None) \
        else d.p_pass
    return PairPrediction(
        p_pass=p_pass,
        p_yield=1.0 - p_pass,
        v_pass=d.v_pass,
        v_yield=d.v_yield,
        p_interacting_yields=np.asarray(p_iy, dtype=float),
        ttc_target=inputs.ttc_target,
        ttc_interacting=inputs.ttc_interacting,
        s_target=inputs.s_target,
        s_interacting=inputs.s_interacting,
        u_pass_yield=np.asarray(u_py, dtype=float),
        u_pass_noyield=np.asarray(u_pny, dtype=float),
        u_yield=np.asarray(u_y, dtype=float),
        p_pass_if_ego_yields=np.asarray(if_yields, dtype=float),
        p_pass_if_ego_continues=np.asarray(if_continues, dtype=float),
        p_interacting_exits=np.asarray(q, dtype=float),
        s_pass=inputs.s_pass,
        s_yield=inputs.s_yield,
    )


def predict_windows(windows: PairWindows, model: ModelFile) -> PairPrediction:
    """The full prediction of B pairs from their history windows and a parameter file."""
    return predict_from_inputs(pair_inputs(windows, model.utility), model.cpt, model.interaction, model.route)


def explain(row: dict[str, float], target_id: object = "target", interacting_id: object = "other") -> str:
    """A one-paragraph explanation of one prediction a person can read."""
    p = row["p_pass"]
    verdict = "PASS (go before)" if p >= 0.5 else "YIELD (let it go first)"
    return (
        f"Vehicle {target_id} is predicted to {verdict} vehicle {interacting_id}: P(pass) = {p:.2f}. "
        f"It is {-row['s_target']:.1f} m and {row['ttc_target']:.1f} s from the conflict point; "
        f"{interacting_id} is {-row['s_interacting']:.1f} m and {row['ttc_interacting']:.1f} s away, "
        + (f"may leave its path before the conflict point ({row['p_interacting_exits']:.2f}), "
           if row.get("p_interacting_exits", 0.0) > 0.005 else "")
        + f"so the chance that {interacting_id} yields is taken as {row['p_interacting_yields']:.2f}. "
        f"Passing is worth {row['u_pass_yield']:.1f} if it yields and {row['u_pass_noyield']:.1f} if it "
        f"does not (it must brake, or share the conflict zone); yielding is worth {row['u_yield']:.1f}. "
        f"With the driver's "
        f"probability weighting the prospect values are V(pass) = {row['v_pass']:.2f} and "
        f"V(yield) = {row['v_yield']:.2f}."
    )


def warm_up_prediction(model: ModelFile, window: int = 10) -> PairPrediction:
    """Predict one synthetic pair with ``model``: every compiled kernel of its kind is loaded now.

    The node calls it at start and for every model file it takes at run time, so that no frame pays
    for a kernel's first use (seconds uncached; the interactive model's per-step bounds are a second
    specialisation of the solver that :func:`~cpt_predictor.utility.solver.warm_up` does not load).
    """
    dt = float(model.utility.dt)
    k = np.arange(window, dtype=float)
    windows = PairWindows(s_T=(-30.0 + 5.0 * dt * k)[None, :], v_T=np.full((1, window), 5.0),
                          s_I=(-40.0 + 8.0 * dt * k)[None, :], v_I=np.full((1, window), 8.0),
                          stop_line_s=np.array([-3.0]))
    return predict_windows(windows, model)
