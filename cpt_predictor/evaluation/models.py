"""Registry of the models ``cpt-predictor evaluate`` can compare: name -> factory.

A factory is called as ``factory(seed)`` and returns a fresh unfitted model with
``fit(train_frames) -> self`` and ``predict_proba(frames) -> Pr(a_p)`` of shape ``(N,)``
(:class:`PassYieldModel`).  Protocols call the factory once per fold, so no state leaks between
folds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Protocol

import numpy as np


class PassYieldModel(Protocol):
    """What the evaluation protocols need from a model."""

    def fit(self, frames: Any) -> PassYieldModel:
        """Fit on a FrameSet; returns self."""
        ...

    def predict_proba(self, frames: Any) -> np.ndarray:
        """Pr(a_p) of each frame, shape (N,)."""
        ...


ModelFactory = Callable[[int], PassYieldModel]


class ModelNotAvailableError(RuntimeError):
    """A registered model cannot be built here (a missing optional dependency)."""

    user_facing = True


def _ttc(seed: int) -> PassYieldModel:
    from cpt_predictor.evaluation.baselines import TtcRuleModel

    return TtcRuleModel()


def _logistic(seed: int) -> PassYieldModel:
    from cpt_predictor.evaluation.baselines import LogisticModel

    return LogisticModel()


def _logistic_gap(seed: int) -> PassYieldModel:
    from cpt_predictor.evaluation.baselines import LogisticModel

    return LogisticModel(features="gap")


def _lstm(seed: int) -> PassYieldModel:
    from cpt_predictor.evaluation.lstm import LstmModel, require_torch

    try:
        require_torch()
    except ImportError as exc:
        raise ModelNotAvailableError(str(exc)) from exc
    return LstmModel(seed=seed)


def _cpt(name: str) -> ModelFactory:
    def factory(seed: int) -> PassYieldModel:
        from cpt_predictor.evaluation import cpt_models

        return getattr(cpt_models, name)(seed)

    factory.__name__ = name
    return factory


#: The interactive model's ablations (``ablation_<name>``, :mod:`cpt_predictor.evaluation.cpt_models`).
ABLATIONS = ("no_wait", "no_occupancy", "no_headway", "gap_belief", "ttc_belief", "no_asc", "paper_outcomes")

#: name -> factory(seed) of every model ``evaluate`` knows, in report order.
MODEL_FACTORIES: dict[str, ModelFactory] = {
    "ttc": _ttc,
    "logistic": _logistic,
    "logistic_gap": _logistic_gap,
    "lstm": _lstm,
    # CPT and its EUT special case (cpt_predictor/evaluation/cpt_models.py): theta from the shipped
    # parameter file, the CPT parameters fitted per fold by logistic regression.
    # the interactive model and its ablations: theta from the shipped file (IOC), the
    # decision-level parameters fitted per fold
    "cpt": _cpt("cpt"),
    "eut_interactive": _cpt("eut_interactive"),
    **{f"ablation_{a}": _cpt(f"ablation_{a}") for a in ABLATIONS},
    # the paper's model (preset paper)
    "eut": _cpt("eut"),
    "cpt_rank": _cpt("cpt_rank"),
    "cpt_eq12": _cpt("cpt_eq12"),
    "cpt_full": _cpt("cpt_full"),
}

#: Models ``evaluate`` runs when ``--models`` is not given (the ablations only when named).
DEFAULT_MODELS: tuple[str, ...] = tuple(m for m in MODEL_FACTORIES if not m.startswith("ablation_"))


def resolve_models(names: Iterable[str]) -> dict[str, ModelFactory]:
    """The factories of ``names`` in the given order, checked to exist and to be buildable.

    Raises ``ValueError`` for an unknown name (listing the known ones) and
    :class:`ModelNotAvailableError` for a model that cannot be built here (e.g. the LSTM without
    PyTorch), before any data is processed.
    """
    out: dict[str, ModelFactory] = {}
    for name in names:
        if name not in MODEL_FACTORIES:
            raise ValueError(f"unknown model {name!r}; known models: {', '.join(MODEL_FACTORIES)}")
        if name in out:
            raise ValueError(f"model {name!r} given twice")
        factory = MODEL_FACTORIES[name]
        factory(0)  # builds an unfitted model: raises ModelNotAvailableError early
        out[name] = factory
    if not out:
        raise ValueError("no models selected")
    return out
