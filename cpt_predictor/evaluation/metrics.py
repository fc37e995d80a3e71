"""Scores of predicted pass probabilities against observed pass/yield labels.

Every function takes ``y`` (the labels, True / 1 = the target passed first) and ``p`` (the
predicted Pr(a_p), in [0, 1]) of equal length and validates them: a shape mismatch, an empty
input, a NaN or a probability outside [0, 1] raises ``ValueError`` naming the problem.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import rankdata

FloatArray = np.ndarray

#: Probabilities are clipped to [EPS, 1 - EPS] in the log loss so a confident miss costs ~34.5 nats, not inf.
LOG_LOSS_EPS = 1e-15

#: Default edges (s) of the time-before-conflict-point bins of :func:`accuracy_by_time`.
DEFAULT_TIME_EDGES_S: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, math.inf)


def _checked(y: ArrayLike, p: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(y as float 0/1, p as float)`` after validating shapes and values."""
    y_arr = np.asarray(y)
    p_arr = np.asarray(p, dtype=float)
    if y_arr.ndim != 1 or p_arr.ndim != 1:
        raise ValueError(f"labels and probabilities must be 1-D, got shapes {y_arr.shape} and {p_arr.shape}")
    if y_arr.shape != p_arr.shape:
        raise ValueError(f"labels and probabilities differ in length: {y_arr.shape[0]} vs {p_arr.shape[0]}")
    if y_arr.size == 0:
        raise ValueError("no samples to score (empty labels and probabilities)")
    y_f = y_arr.astype(float)
    if not np.all((y_f == 0.0) | (y_f == 1.0)):
        bad = y_arr[~((y_f == 0.0) | (y_f == 1.0))][0]
        raise ValueError(f"labels must be 0/1 or boolean, got {bad!r}")
    if not np.all(np.isfinite(p_arr)):
        raise ValueError(f"probabilities contain {int(np.sum(~np.isfinite(p_arr)))} non-finite value(s)")
    if np.any(p_arr < 0.0) or np.any(p_arr > 1.0):
        raise ValueError(f"probabilities must lie in [0, 1], got min {p_arr.min()!r}, max {p_arr.max()!r}")
    return y_f, p_arr


def predicted_pass(p: ArrayLike, threshold: float = 0.5) -> np.ndarray:
    """The hard prediction: pass where Pr(a_p) > ``threshold``.

    An exact tie (p = 0.5, e.g. the TTC rule with two stopped vehicles) predicts yield, the
    target's duty by the right-of-way rule.
    """
    return np.asarray(p, dtype=float) > threshold


def success_rate(y: ArrayLike, p: ArrayLike, threshold: float = 0.5) -> float:
    """The paper's success rate: the fraction of correct hard predictions (accuracy at 0.5)."""
    y_f, p_arr = _checked(y, p)
    return float(np.mean(predicted_pass(p_arr, threshold) == (y_f == 1.0)))


def log_loss(y: ArrayLike, p: ArrayLike, eps: float = LOG_LOSS_EPS) -> float:
    """Mean binary cross-entropy in nats, -mean(y ln p + (1 - y) ln(1 - p)), p clipped to [eps, 1 - eps].

    The intended reading of the paper's eq. ``regression`` (docs/model.md, point 3).
    """
    y_f, p_arr = _checked(y, p)
    pc = np.clip(p_arr, eps, 1.0 - eps)
    return float(-np.mean(y_f * np.log(pc) + (1.0 - y_f) * np.log1p(-pc)))


def brier_score(y: ArrayLike, p: ArrayLike) -> float:
    """Mean squared error of the probability, mean((p - y)^2)."""
    y_f, p_arr = _checked(y, p)
    return float(np.mean((p_arr - y_f) ** 2))


def roc_auc(y: ArrayLike, p: ArrayLike) -> float:
    """Area under the ROC curve via the Mann-Whitney rank statistic; ties count one half.

    AUC = (sum of the positives' average ranks - n1 (n1 + 1) / 2) / (n1 n0).  Undefined when only
    one class is present: returns NaN (reported as n/a) rather than a made-up number.
    """
    y_f, p_arr = _checked(y, p)
    n1 = float(np.sum(y_f))
    n0 = float(y_f.size - n1)
    if n1 == 0.0 or n0 == 0.0:
        return math.nan
    ranks = rankdata(p_arr, method="average")
    return float((np.sum(ranks[y_f == 1.0]) - n1 * (n1 + 1.0) / 2.0) / (n1 * n0))


@dataclass(frozen=True)
class ReliabilityDiagram:
    """Per-bin data of a reliability diagram over equal-width bins of [0, 1].

    ``edges`` has ``n_bins + 1`` entries; bin i is [edges[i], edges[i+1]) and the last bin also
    holds p = 1.  Empty bins have count 0 and NaN means.
    """

    edges: FloatArray
    mean_predicted: FloatArray
    observed_frequency: FloatArray
    count: np.ndarray

    @property
    def expected_calibration_error(self) -> float:
        """ECE = sum over bins of (count / N) |observed frequency - mean predicted|."""
        filled = self.count > 0
        n = float(np.sum(self.count))
        gaps = np.abs(self.observed_frequency[filled] - self.mean_predicted[filled])
        return float(np.sum(self.count[filled] / n * gaps))


def bin_indices(p: ArrayLike, n_bins: int) -> np.ndarray:
    """Index in 0..n_bins-1 of the equal-width bin of [0, 1] holding each probability (1.0 -> last bin)."""
    if n_bins < 1:
        raise ValueError(f"n_bins must be >= 1, got {n_bins}")
    inner = np.linspace(0.0, 1.0, n_bins + 1)[1:-1]
    return np.searchsorted(inner, np.asarray(p, dtype=float), side="right").astype(np.int64)


def reliability_diagram(y: ArrayLike, p: ArrayLike, n_bins: int = 10) -> ReliabilityDiagram:
    """Mean predicted probability, observed pass frequency and count in each of ``n_bins`` equal-width bins."""
    y_f, p_arr = _checked(y, p)
    idx = bin_indices(p_arr, n_bins)
    count = np.bincount(idx, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_pred = np.bincount(idx, weights=p_arr, minlength=n_bins) / count
        observed = np.bincount(idx, weights=y_f, minlength=n_bins) / count
    return ReliabilityDiagram(
        edges=np.linspace(0.0, 1.0, n_bins + 1),
        mean_predicted=np.where(count > 0, mean_pred, np.nan),
        observed_frequency=np.where(count > 0, observed, np.nan),
        count=count,
    )


def expected_calibration_error(y: ArrayLike, p: ArrayLike, n_bins: int = 10) -> float:
    """ECE with ``n_bins`` equal-width bins (see :class:`ReliabilityDiagram`)."""
    return reliability_diagram(y, p, n_bins).expected_calibration_error


@dataclass(frozen=True)
class AccuracyByTime:
    """Success rate in bins of time before the conflict point; bin i is [edges[i], edges[i+1])."""

    edges: FloatArray
    accuracy: FloatArray
    count: np.ndarray

    def labels(self) -> list[str]:
        """Human-readable bin labels such as ``"1-2 s"`` and ``">= 6 s"``."""
        out = []
        for lo, hi in zip(self.edges[:-1], self.edges[1:], strict=True):
            out.append(f">= {lo:g} s" if math.isinf(hi) else f"{lo:g}-{hi:g} s")
        return out


def accuracy_by_time(
    y: ArrayLike,
    p: ArrayLike,
    time_to_arrival_s: ArrayLike,
    edges: Sequence[float] = DEFAULT_TIME_EDGES_S,
) -> AccuracyByTime:
    """Success rate as a function of time before the first vehicle reaches the conflict point.

    ``time_to_arrival_s`` (seconds, >= 0) is binned by ``edges`` (increasing; use ``inf`` as the
    last edge to catch everything).  Times outside [edges[0], edges[-1]) raise ``ValueError``.
    Empty bins have count 0 and accuracy NaN.
    """
    y_f, p_arr = _checked(y, p)
    t = np.asarray(time_to_arrival_s, dtype=float)
    e = np.asarray(edges, dtype=float)
    if t.shape != p_arr.shape:
        raise ValueError(f"time_to_arrival_s has shape {t.shape}, expected {p_arr.shape}")
    if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0):
        raise ValueError(f"time bin edges must be strictly increasing with at least 2 entries, got {list(edges)}")
    if np.any(np.isnan(t)):
        raise ValueError(f"time_to_arrival_s contains {int(np.sum(np.isnan(t)))} NaN value(s)")
    outside = (t < e[0]) | (t >= e[-1])
    if np.any(outside):
        raise ValueError(f"time_to_arrival_s {t[outside][0]!r} lies outside the bins [{e[0]:g}, {e[-1]:g})")
    idx = np.searchsorted(e, t, side="right") - 1
    n_bins = e.size - 1
    count = np.bincount(idx, minlength=n_bins)
    correct = (predicted_pass(p_arr) == (y_f == 1.0)).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        acc = np.bincount(idx, weights=correct, minlength=n_bins) / count
    return AccuracyByTime(edges=e, accuracy=np.where(count > 0, acc, np.nan), count=count)


#: Names of the scalar metrics of :func:`all_metrics`, in report order.
METRIC_NAMES: tuple[str, ...] = ("success_rate", "log_loss", "brier", "roc_auc", "ece")


def all_metrics(y: ArrayLike, p: ArrayLike, n_bins: int = 10) -> dict[str, float]:
    """Every scalar metric of this module, keyed by :data:`METRIC_NAMES`."""
    return {
        "success_rate": success_rate(y, p),
        "log_loss": log_loss(y, p),
        "brier": brier_score(y, p),
        "roc_auc": roc_auc(y, p),
        "ece": expected_calibration_error(y, p, n_bins),
    }
