"""CPT and EUT as models of the evaluation protocols (``fit(frames)``, ``predict_proba(frames)``).

The utilities of a frame (Assumption 2) depend only on the frame and the utility weights theta,
not on the CPT parameters or the labels, so they are computed once per frame and cached for all
folds and models (:func:`cached_inputs`); each fold then fits only the CPT parameters by logistic
regression (:func:`cpt_predictor.pair.cpt_fit.fit_cpt`) on its training frames.  theta comes from a
parameter file (default: the shipped ``config/cpt_params.yaml`` for the interactive model and
``config/cpt_params_paper.yaml`` for the paper's, both learned by IOC on decision-free segments, i.e.
without labels).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from cpt_predictor.model.decision import CptParameters, InteractionParameters, Weighting
from cpt_predictor.model.model_file import ModelFile, UtilityModel, default_model_path, load_model, paper_model_path
from cpt_predictor.pair.cpt_fit import (
    FULL_FREE,
    INTERACTIVE_CPT_FREE,
    INTERACTIVE_EUT_FREE,
    PAPER_FREE,
    fit_cpt,
    fit_interactive,
)
from cpt_predictor.pair.pair_model import PairInputs, predict_from_inputs

_CACHE: dict[UtilityModel, tuple[dict[tuple, int], list[PairInputs]]] = {}


def frame_keys(frames: Any) -> list[tuple]:
    """A key per frame that identifies it across FrameSets (file, zone, target, interacting, time)."""
    return list(zip(frames.file.tolist(), frames.zone_id.tolist(), frames.target_id.tolist(),
                    frames.interacting_id.tolist(), frames.t_ms.tolist(), strict=True))


def cached_inputs(frames: Any, utility: UtilityModel) -> PairInputs:
    """The pair inputs of ``frames`` under ``utility``; computed once per distinct frame."""
    from cpt_predictor.training import frame_inputs

    index, parts = _CACHE.setdefault(utility, ({}, []))
    keys = frame_keys(frames)
    missing = [i for i, k in enumerate(keys) if k not in index]
    if missing:
        new = frame_inputs(frames.subset(np.array(missing)), utility)
        base = sum(len(p.u_yield) for p in parts)
        parts.append(new)
        for j, i in enumerate(missing):
            index[keys[i]] = base + j
        _CACHE[utility] = (index, [PairInputs.concat(parts)])
        parts = _CACHE[utility][1]
    rows = np.array([index[k] for k in keys], dtype=np.int64)
    return parts[0].subset(rows)


class CptModel:
    """CPT (or its EUT special case) with theta fixed and the ``free`` CPT parameters fitted per fold."""

    def __init__(self, weighting: Weighting = Weighting.RANK_DEPENDENT, free: tuple[str, ...] = PAPER_FREE,
                 base: CptParameters | None = None, model: ModelFile | None = None) -> None:
        """``base``: the starting / fixed CPT parameters; ``model``: where theta comes from."""
        self.model = model or load_model(paper_model_path())
        self.free = free
        self.params = replace(base or CptParameters(), weighting=weighting)
        self.fit_ = None

    def fit(self, frames: Any) -> CptModel:
        """Fit the free parameters on ``frames``; returns self."""
        inputs = cached_inputs(frames, self.model.utility)
        self.fit_ = fit_cpt(inputs, frames.label_pass, self.params, free=self.free)
        self.params = self.fit_.params
        return self

    def predict_proba(self, frames: Any) -> np.ndarray:
        """Pr(a_p) of each frame."""
        return predict_from_inputs(cached_inputs(frames, self.model.utility), self.params).p_pass


def cpt_rank(seed: int = 0) -> CptModel:
    """The paper's CPT: alpha and gamma fitted, rank-dependent weights."""
    return CptModel(Weighting.RANK_DEPENDENT, PAPER_FREE)


def cpt_eq12(seed: int = 0) -> CptModel:
    """The paper's CPT with the printed pairing of eq. decision_making_formulation_1."""
    return CptModel(Weighting.PAPER_EQ12, PAPER_FREE)


def cpt_full(seed: int = 0) -> CptModel:
    """The full CPT: alpha, beta, lambda, gamma, delta, u0 and the temperature fitted."""
    return CptModel(Weighting.RANK_DEPENDENT, FULL_FREE)


def eut(seed: int = 0) -> CptModel:
    """Expected utility (alpha = beta = gamma = delta = lambda = 1) with the soft-max temperature fitted."""
    return CptModel(Weighting.RANK_DEPENDENT, ("temperature",))


class InteractiveModel:
    """The interactive model (the outcome trajectories of :mod:`cpt_predictor.utility.outcomes`) with theta fixed
    and its decision-level parameters fitted per fold.

    ``stages``: the parameters fitted, stage by stage (:func:`~cpt_predictor.pair.cpt_fit.fit_interactive`);
    ``interaction``: the starting / fixed interaction parameters (an ablation fixes a weight at 0 by
    leaving it out of the stages); ``utility``: overrides of the utility settings (e.g. the reaction time).
    theta and the reaction time come from the shipped parameter file if it is interactive.
    """

    def __init__(self, stages: tuple[tuple[str, ...], ...], interaction: InteractionParameters | None = None,
                 model: ModelFile | None = None, ttc_belief: bool = False, **utility: Any) -> None:
        """See the class docstring; ``ttc_belief``: p_Iy from the TTC gap features only (the paper's belief)."""
        from cpt_predictor.training import interactive_utility

        self.model = model or load_model(default_model_path())
        base = self.model.utility if self.model.kind == "interactive" else interactive_utility(self.model.utility)
        self.utility = replace(base, **utility)
        self.stages = stages
        self.interaction = interaction or InteractionParameters()
        self.params = CptParameters()
        self.ttc_belief = ttc_belief
        self.fit_ = None

    def inputs_for(self, frames: Any) -> PairInputs:
        """The pair inputs of ``frames`` under this model's utility (cached), as its belief sees them."""
        inputs = cached_inputs(frames, self.utility)
        if self.ttc_belief:  # the belief sees only the TTC gap: arrival times at constant speed
            inputs = replace(inputs, t_target=inputs.ttc_target, t_interacting=inputs.ttc_interacting)
        return inputs

    def fit(self, frames: Any) -> InteractiveModel:
        """Fit the free parameters on ``frames``; returns self."""
        inputs = self.inputs_for(frames)
        ok = np.flatnonzero(inputs.valid)
        self.fit_ = fit_interactive(inputs.subset(ok), np.asarray(frames.label_pass)[ok], self.params,
                                    self.interaction, stages=self.stages)
        self.params, self.interaction = self.fit_.params, self.fit_.interaction
        return self

    def predict_proba(self, frames: Any) -> np.ndarray:
        """Pr(a_p) of each frame (0.5 where the utilities could not be computed)."""
        p = predict_from_inputs(self.inputs_for(frames), self.params, self.interaction).p_pass
        return np.where(np.isfinite(p), p, 0.5)


_GAP_ONLY = tuple(k for k in INTERACTIVE_EUT_FREE if k not in
                  ("belief_d_target", "belief_v_target", "belief_d_interacting", "belief_v_interacting"))


def cpt(seed: int = 0) -> InteractiveModel:
    """The interactive CPT model as shipped: the EUT stage, then alpha, beta, gamma, delta and u0."""
    return InteractiveModel((INTERACTIVE_EUT_FREE, INTERACTIVE_CPT_FREE))


def eut_interactive(seed: int = 0) -> InteractiveModel:
    """The interactive model's expected-utility special case (alpha = beta = gamma = delta = lambda = 1, u0 = 0)."""
    return InteractiveModel((INTERACTIVE_EUT_FREE,))


# Ablations of the interactive model, each one part removed; on its expected-utility stage (five times
# cheaper to fit than the CPT stage, which changes the cross-validated numbers by < 0.1 point).


def _without(*names: str) -> tuple[tuple[str, ...], ...]:
    return (tuple(k for k in INTERACTIVE_EUT_FREE if k not in names),)


def ablation_no_wait(seed: int = 0) -> InteractiveModel:
    """No waiting term: yielding costs only its trajectory within the horizon."""
    return InteractiveModel(_without("wait_weight", "wait_headway_s"), InteractionParameters(wait_weight=0.0))


def ablation_no_occupancy(seed: int = 0) -> InteractiveModel:
    """No zone-sharing term: a failed pass costs only its braking and its wait."""
    return InteractiveModel(_without("occupancy_weight", "headway_s"), InteractionParameters(occupancy_weight=0.0))


def ablation_no_headway(seed: int = 0) -> InteractiveModel:
    """Zone sharing without headways: only the seconds both vehicles are inside the zone together."""
    return InteractiveModel(_without("headway_s", "wait_headway_s"),
                            InteractionParameters(headway_s=0.0, wait_headway_s=0.0))


def ablation_gap_belief(seed: int = 0) -> InteractiveModel:
    """The belief sees only the arrival-time gap (no distances or speeds)."""
    return InteractiveModel((_GAP_ONLY,))


def ablation_ttc_belief(seed: int = 0) -> InteractiveModel:
    """The belief sees only the TTC gap at constant speeds (the paper's p_Iy, with a learned scale and offset)."""
    return InteractiveModel((_GAP_ONLY,), ttc_belief=True)


def ablation_no_asc(seed: int = 0) -> InteractiveModel:
    """No alternative-specific constant of yielding."""
    return InteractiveModel(_without("asc_yield"))


def ablation_paper_outcomes(seed: int = 0) -> InteractiveModel:
    """No interaction terms at all and no ASC: the new outcome trajectories with the learned belief only."""
    return InteractiveModel(_without("wait_weight", "wait_headway_s", "occupancy_weight", "headway_s", "asc_yield"),
                            InteractionParameters(wait_weight=0.0, occupancy_weight=0.0))
