"""Baseline pass/yield predictors: the paper's TTC rule and a logistic regression.

Both read the last sample of each frame's window (the present).  Models follow the evaluation
protocol: ``fit(train_frames) -> self`` and ``predict_proba(frames) -> Pr(a_p)`` of shape ``(N,)``.
The paper's LSTM lives in :mod:`cpt_predictor.evaluation.lstm` (it needs PyTorch).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit, logit

from cpt_predictor.model.decision import time_to_conflict, ttc_rule_prob_pass

#: Columns of :func:`kinematic_features`.
KINEMATIC_FEATURES: tuple[str, ...] = (
    "ttc_target",
    "ttc_interacting",
    "distance_target",
    "distance_interacting",
    "speed_target",
    "speed_interacting",
)


def _last(frames: Any, name: str) -> np.ndarray:
    """The last window sample of field ``name`` as float, validated to be a finite (N, W) array."""
    arr = np.asarray(getattr(frames, name), dtype=float)
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise ValueError(f"FrameSet field {name!r} must have shape (N, W) with W >= 1, got {arr.shape}")
    last = arr[:, -1]
    if not np.all(np.isfinite(last)):
        raise ValueError(f"FrameSet field {name!r} has {int(np.sum(~np.isfinite(last)))} non-finite last sample(s)")
    return last


def last_sample_ttcs(frames: Any) -> tuple[np.ndarray, np.ndarray]:
    """(TTC_T, TTC_I) at the last sample of each window, eq. ``TTC_cal`` via :func:`time_to_conflict`."""
    return (
        time_to_conflict(_last(frames, "s_T"), _last(frames, "v_T")),
        time_to_conflict(_last(frames, "s_I"), _last(frames, "v_I")),
    )


def kinematic_features(frames: Any) -> np.ndarray:
    """(N, 6) inputs of the logistic baseline, columns :data:`KINEMATIC_FEATURES`, at the last sample.

    Distances are the remaining distances to the conflict point, -s (negative once past it).
    """
    ttc_t, ttc_i = last_sample_ttcs(frames)
    return np.column_stack(
        [ttc_t, ttc_i, -_last(frames, "s_T"), -_last(frames, "s_I"), _last(frames, "v_T"), _last(frames, "v_I")]
    )


#: Columns of :func:`gap_features`: the issue-17 peer's inputs.
GAP_FEATURES: tuple[str, ...] = ("ttc_gap", "s_target", "s_interacting", "speed_target", "speed_interacting")


def gap_features(frames: Any) -> np.ndarray:
    """(N, 5) inputs of the logistic regression on (TTC gap, s_T, s_I, v_T, v_I) at the last sample, columns
    :data:`GAP_FEATURES` (TTC gap = TTC_I - TTC_T, eq. ``TTC_cal``)."""
    ttc_t, ttc_i = last_sample_ttcs(frames)
    return np.column_stack([ttc_i - ttc_t, _last(frames, "s_T"), _last(frames, "s_I"), _last(frames, "v_T"),
                            _last(frames, "v_I")])


#: The logistic regression's feature sets: name -> (N, F) features of a FrameSet (or pair windows).
FEATURE_SETS = {"kinematic": kinematic_features, "gap": gap_features}


def _labels(frames: Any) -> np.ndarray:
    y = np.asarray(frames.label_pass)
    if y.ndim != 1:
        raise ValueError(f"FrameSet field 'label_pass' must have shape (N,), got {y.shape}")
    return y.astype(float)


class TtcRuleModel:
    """The TTC rule, Pr(a_p) = 1 / (1 + exp(TTC_T - TTC_I)), eq. ``TTC_model``; nothing to fit."""

    def fit(self, frames: Any) -> TtcRuleModel:
        """No-op (the rule has no parameters); returns self."""
        return self

    def predict_proba(self, frames: Any) -> np.ndarray:
        """Pr(a_p) from the last sample's TTCs."""
        return np.asarray(ttc_rule_prob_pass(*last_sample_ttcs(frames)), dtype=float)


class LogisticModel:
    """L2-regularised logistic regression on standardised features: :func:`kinematic_features` (default) or,
    ``features="gap"``, the issue-17 peer's (TTC gap, s_T, s_I, v_T, v_I) (:func:`gap_features`).

    Minimises sum_i BCE(y_i, sigmoid(b + x_i . w)) + l2 / 2 |w|^2 (the intercept is not penalised)
    with L-BFGS and the analytic gradient.  A training set with one class only gives the
    constant (Laplace-smoothed) base rate instead of a diverging intercept.
    """

    def __init__(self, l2: float = 1.0, features: str = "kinematic") -> None:
        """``l2``: penalty weight on the standardised coefficients (>= 0); ``features``: a :data:`FEATURE_SETS` key."""
        if not l2 >= 0.0:
            raise ValueError(f"l2 must be >= 0, got {l2!r}")
        if features not in FEATURE_SETS:
            raise ValueError(f"features must be one of {sorted(FEATURE_SETS)}, got {features!r}")
        self.l2 = float(l2)
        self.features = FEATURE_SETS[features]
        self.mean_: np.ndarray | None = None
        self.scale_: np.ndarray | None = None
        self.coef_: np.ndarray | None = None
        self.intercept_: float = 0.0

    def _standardised(self, frames: Any) -> np.ndarray:
        if self.mean_ is None or self.scale_ is None:
            raise RuntimeError("LogisticModel.predict_proba called before fit")
        return (self.features(frames) - self.mean_) / self.scale_

    def fit(self, frames: Any) -> LogisticModel:
        """Fit mean/scale of the features and the coefficients on ``frames``; returns self."""
        x_raw = self.features(frames)
        y = _labels(frames)
        if y.size == 0:
            raise ValueError("cannot fit LogisticModel on an empty FrameSet")
        self.mean_ = x_raw.mean(axis=0)
        std = x_raw.std(axis=0)
        self.scale_ = np.where(std > 1e-12, std, 1.0)
        x = (x_raw - self.mean_) / self.scale_
        n_pos = float(y.sum())
        if n_pos in (0.0, float(y.size)):
            self.coef_ = np.zeros(x.shape[1])
            self.intercept_ = float(logit((n_pos + 0.5) / (y.size + 1.0)))
            return self
        xb = np.column_stack([np.ones(len(y)), x])
        penalty = np.full(xb.shape[1], self.l2)
        penalty[0] = 0.0

        def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
            z = xb @ theta
            loss = np.sum(np.logaddexp(0.0, z) - y * z) + 0.5 * np.sum(penalty * theta**2)
            grad = xb.T @ (expit(z) - y) + penalty * theta
            return float(loss), grad

        theta0 = np.zeros(xb.shape[1])
        theta0[0] = logit(np.clip(n_pos / y.size, 1e-6, 1 - 1e-6))
        res = minimize(objective, theta0, jac=True, method="L-BFGS-B", options={"maxiter": 1000})
        if not np.all(np.isfinite(res.x)):
            raise RuntimeError(f"LogisticModel fit diverged: {res.message}")
        self.intercept_ = float(res.x[0])
        self.coef_ = res.x[1:]
        return self

    def predict_proba(self, frames: Any) -> np.ndarray:
        """Pr(a_p) = sigmoid(b + x . w) on the standardised features."""
        x = self._standardised(frames)
        assert self.coef_ is not None
        return expit(self.intercept_ + x @ self.coef_)
