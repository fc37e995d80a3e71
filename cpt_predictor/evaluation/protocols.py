"""Evaluation protocols: which frames train and which test each model, and the tidy results.

* :func:`experiment_by_pair` — the paper's experiment 1: k-fold cross-validation split *by pair*
  (no frame of a test pair is seen in training);
* :func:`experiment_shuffled_frames` — experiment 2: frames shuffled and split 80/20 regardless of
  pair (neighbouring, overlapping windows of one pair land on both sides: a leak, docs/model.md, point 6);
* :func:`cross_scenario` — train on one FrameSet (e.g. DR_USA_Roundabout_FT), test on another
  (e.g. DR_CHN_Roundabout_LN);
* :func:`data_efficiency` — metrics against the number of training pairs, on held-out pairs,
  over seeded repeats (nested training subsets within a repeat).

Every protocol takes ``factories`` (name -> ``factory(seed)``, see :mod:`.models`), builds a fresh
model per fold, and returns :class:`EvaluationResults`: one tidy row per (protocol, model, fold)
with every metric of :func:`~cpt_predictor.evaluation.metrics.all_metrics`, plus the test
predictions for the plots.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cpt_predictor.data.splits import split_by_pair, split_pairs_holdout, split_shuffled_frames
from cpt_predictor.evaluation.metrics import METRIC_NAMES, all_metrics
from cpt_predictor.evaluation.models import ModelFactory
from cpt_predictor.evaluation.pairs import frames_of_pairs, pair_codes

EXP1 = "exp1_by_pair"
EXP2 = "exp2_shuffled_frames"
CROSS = "cross_scenario"
CURVE = "data_efficiency"

#: Column order of the tidy rows.
ROW_COLUMNS: tuple[str, ...] = (
    "protocol", "model", "fold", "seed", "detail", "n_train_pairs", "n_test_pairs", "n_train", "n_test",
    "fit_s", *METRIC_NAMES,
)

#: Training-set sizes (pairs) of the data-efficiency curve; ``None`` means all pairs of the pool.
DEFAULT_CURVE_SIZES: tuple[int | None, ...] = (5, 10, 20, 40, None)

OnFit = Callable[[str], None]


@dataclass(frozen=True)
class FoldPredictions:
    """Test-set predictions of one model in one fold."""

    protocol: str
    model: str
    fold: int
    n_train_pairs: int
    label_pass: np.ndarray
    p_pass: np.ndarray
    time_to_arrival_s: np.ndarray


@dataclass
class EvaluationResults:
    """Tidy rows (one per protocol, model, fold) and the matching test predictions."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    predictions: list[FoldPredictions] = field(default_factory=list)

    def extend(self, other: EvaluationResults) -> EvaluationResults:
        """Append ``other``'s rows and predictions; returns self."""
        self.rows.extend(other.rows)
        self.predictions.extend(other.predictions)
        return self

    def protocols(self) -> list[str]:
        """Protocol names in order of first appearance."""
        return list(dict.fromkeys(r["protocol"] for r in self.rows))

    def models(self, protocol: str | None = None) -> list[str]:
        """Model names (of one protocol, or all) in order of first appearance."""
        return list(dict.fromkeys(r["model"] for r in self.rows if protocol in (None, r["protocol"])))

    def select(self, protocol: str, model: str | None = None) -> list[dict[str, Any]]:
        """The rows of one protocol (and model)."""
        return [r for r in self.rows if r["protocol"] == protocol and model in (None, r["model"])]

    def pooled(self, protocol: str, model: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(label_pass, p_pass, time_to_arrival_s) of every test fold of one protocol and model, concatenated."""
        preds = [p for p in self.predictions if p.protocol == protocol and p.model == model]
        if not preds:
            raise KeyError(f"no predictions for protocol {protocol!r}, model {model!r}")
        return (
            np.concatenate([p.label_pass for p in preds]),
            np.concatenate([p.p_pass for p in preds]),
            np.concatenate([p.time_to_arrival_s for p in preds]),
        )

    def write_csv(self, path: str | Path) -> Path:
        """Write the tidy rows as CSV (full precision); returns the path."""
        path = Path(path)
        with path.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(ROW_COLUMNS))
            writer.writeheader()
            for row in self.rows:
                writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
        return path


def _n_frames(frames: Any) -> int:
    return int(np.asarray(frames.label_pass).shape[0])


def _checked_proba(name: str, p: Any, n: int) -> np.ndarray:
    arr = np.asarray(p, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"model {name!r} returned p_pass of shape {arr.shape}, expected ({n},)")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or np.any(arr > 1.0):
        raise ValueError(f"model {name!r} returned p_pass outside [0, 1] or non-finite")
    return arr


def evaluate_fold(
    protocol: str,
    name: str,
    factory: ModelFactory,
    train: Any,
    test: Any,
    *,
    fold: int,
    seed: int,
    detail: str = "",
    by: str = "pair",
) -> tuple[dict[str, Any], FoldPredictions]:
    """Fit a fresh ``factory(seed)`` on ``train``, predict ``test``, score it: (tidy row, predictions)."""
    n_test = _n_frames(test)
    if _n_frames(train) == 0 or n_test == 0:
        raise ValueError(f"{protocol} fold {fold}: empty training ({_n_frames(train)}) or test ({n_test}) set")
    model = factory(seed)
    t0 = time.perf_counter()
    model.fit(train)
    fit_s = time.perf_counter() - t0
    p = _checked_proba(name, model.predict_proba(test), n_test)
    y = np.asarray(test.label_pass).astype(bool)
    tta = np.asarray(test.time_to_arrival_s, dtype=float)
    n_train_pairs = int(np.unique(pair_codes(train, by)).size)
    row: dict[str, Any] = {
        "protocol": protocol,
        "model": name,
        "fold": fold,
        "seed": seed,
        "detail": detail,
        "n_train_pairs": n_train_pairs,
        "n_test_pairs": int(np.unique(pair_codes(test, by)).size),
        "n_train": _n_frames(train),
        "n_test": n_test,
        "fit_s": fit_s,
        **all_metrics(y, p),
    }
    preds = FoldPredictions(protocol, name, fold, n_train_pairs, y, p, tta)
    return row, preds


def _run(
    protocol: str,
    factories: Mapping[str, ModelFactory],
    splits: Iterable[tuple[int, int, Any, Any, str]],
    on_fit: OnFit | None,
    by: str = "pair",
) -> EvaluationResults:
    """Evaluate every model on every (fold, seed, train, test, detail) split."""
    out = EvaluationResults()
    for fold, seed, train, test, detail in splits:
        for name, factory in factories.items():
            row, preds = evaluate_fold(
                protocol, name, factory, train, test, fold=fold, seed=seed, detail=detail, by=by
            )
            out.rows.append(row)
            out.predictions.append(preds)
            if on_fit is not None:
                on_fit(f"{protocol} {name} fold {fold}")
    return out


def experiment_by_pair(
    frames: Any,
    factories: Mapping[str, ModelFactory],
    k: int = 5,
    seed: int = 0,
    on_fit: OnFit | None = None,
    by: str = "pair",
) -> EvaluationResults:
    """Experiment 1: k-fold cross-validation with folds disjoint by pair (model seed = seed + fold).

    ``by="target"`` keeps all pairs of one target vehicle in one fold (see :mod:`.pairs`).
    """
    folds = split_by_pair(pair_codes(frames, by), k, seed)
    splits = (
        (i, seed + i, frames.subset(tr), frames.subset(te), f"{k}-fold by {by}")
        for i, (tr, te) in enumerate(folds)
    )
    return _run(EXP1, factories, splits, on_fit, by)


def experiment_shuffled_frames(
    frames: Any,
    factories: Mapping[str, ModelFactory],
    test_fraction: float = 0.2,
    seed: int = 0,
    repeats: int = 1,
    on_fit: OnFit | None = None,
) -> EvaluationResults:
    """Experiment 2: frames shuffled and split (1 - test_fraction) / test_fraction, ``repeats`` times."""
    n = _n_frames(frames)

    def splits() -> Iterable[tuple[int, int, Any, Any, str]]:
        for r in range(repeats):
            tr, te = split_shuffled_frames(n, test_fraction, seed + r)
            detail = f"frames {1 - test_fraction:.0%}/{test_fraction:.0%}"
            yield r, seed + r, frames.subset(tr), frames.subset(te), detail

    return _run(EXP2, factories, splits(), on_fit)


def cross_scenario(
    train_frames: Any,
    test_frames: Any,
    factories: Mapping[str, ModelFactory],
    seed: int = 0,
    detail: str = "",
    on_fit: OnFit | None = None,
) -> EvaluationResults:
    """Train on all of ``train_frames``, test on all of ``test_frames`` (``detail`` e.g. ``"FT -> LN"``)."""
    return _run(CROSS, factories, [(0, seed, train_frames, test_frames, detail)], on_fit)


def curve_sizes(n_pool_pairs: int, sizes: Sequence[int | None] = DEFAULT_CURVE_SIZES) -> list[int]:
    """The training sizes actually used: ``None`` -> all pool pairs, sizes above the pool dropped, sorted, unique."""
    out = set()
    for s in sizes:
        if s is None:
            out.add(n_pool_pairs)
        elif s < 1:
            raise ValueError(f"training-set sizes must be >= 1 pair, got {s}")
        elif s <= n_pool_pairs:
            out.add(int(s))
    return sorted(out)


def data_efficiency(
    frames: Any,
    factories: Mapping[str, ModelFactory],
    sizes: Sequence[int | None] = DEFAULT_CURVE_SIZES,
    repeats: int = 3,
    test_fraction: float = 0.2,
    seed: int = 0,
    on_fit: OnFit | None = None,
    by: str = "pair",
) -> EvaluationResults:
    """Metrics against the number of training pairs.

    Repeat r holds out ``test_fraction`` of the pairs (seed + r) as the test set and trains on the
    first n pairs of a random order of the rest, for each n of :func:`curve_sizes`; ``fold`` = r.
    """
    codes = pair_codes(frames, by)
    n_all = int(codes.max()) + 1 if codes.size else 0

    def splits() -> Iterable[tuple[int, int, Any, Any, str]]:
        for r in range(repeats):
            pool, test_pairs = split_pairs_holdout(n_all, test_fraction, seed + r)
            test = frames.subset(frames_of_pairs(codes, test_pairs))
            order = np.random.default_rng(seed + 10_000 + r).permutation(pool)
            for n in curve_sizes(pool.size, sizes):
                train = frames.subset(frames_of_pairs(codes, order[:n]))
                yield r, seed + r, train, test, f"{n} training {by}s"

    return _run(CURVE, factories, splits(), on_fit, by)


@dataclass(frozen=True)
class EvaluationPlan:
    """What :func:`run_evaluation` runs; ``curve_models`` None = every model in the curve."""

    folds: int = 5
    seed: int = 0
    test_fraction: float = 0.2
    shuffled_repeats: int = 1
    curve_sizes: tuple[int | None, ...] = DEFAULT_CURVE_SIZES
    curve_repeats: int = 3
    curve_models: tuple[str, ...] | None = None
    cross_detail: str = ""
    group_by: str = "pair"

    def curve_factories(self, factories: Mapping[str, ModelFactory]) -> dict[str, ModelFactory]:
        """The factories that take part in the data-efficiency curve."""
        if self.curve_models is None:
            return dict(factories)
        missing = [m for m in self.curve_models if m not in factories]
        if missing:
            raise ValueError(f"curve models {missing} are not among the evaluated models {list(factories)}")
        return {m: factories[m] for m in self.curve_models}

    def n_fits(self, n_pairs: int, factories: Mapping[str, ModelFactory], cross: bool) -> int:
        """Number of model fits :func:`run_evaluation` will do (for a progress bar); ``n_pairs`` by ``group_by``."""
        m = len(factories)
        n_curve = sum(
            len(curve_sizes(split_pairs_holdout(n_pairs, self.test_fraction, self.seed + r)[0].size, self.curve_sizes))
            for r in range(self.curve_repeats)
        )
        return m * (self.folds + self.shuffled_repeats + int(cross)) + len(self.curve_factories(factories)) * n_curve


def run_evaluation(
    frames: Any,
    factories: Mapping[str, ModelFactory],
    plan: EvaluationPlan = EvaluationPlan(),  # frozen dataclass, immutable default
    cross_frames: Any | None = None,
    on_fit: OnFit | None = None,
) -> EvaluationResults:
    """Every protocol on ``frames`` (and the cross-scenario test on ``cross_frames`` when given)."""
    out = EvaluationResults()
    out.extend(experiment_by_pair(frames, factories, plan.folds, plan.seed, on_fit, plan.group_by))
    out.extend(
        experiment_shuffled_frames(frames, factories, plan.test_fraction, plan.seed, plan.shuffled_repeats, on_fit)
    )
    if cross_frames is not None:
        out.extend(cross_scenario(frames, cross_frames, factories, plan.seed, plan.cross_detail, on_fit))
    curve = plan.curve_factories(factories)
    if curve and plan.curve_repeats > 0:
        out.extend(
            data_efficiency(
                frames, curve, plan.curve_sizes, plan.curve_repeats, plan.test_fraction, plan.seed, on_fit,
                plan.group_by,
            )
        )
    return out


def mean_std(values: Iterable[float]) -> tuple[float, float, int]:
    """(mean, sample std (0 for one value), count) over the non-NaN values; NaNs if none."""
    arr = np.asarray([v for v in values if not (isinstance(v, float) and math.isnan(v))], dtype=float)
    if arr.size == 0:
        return math.nan, math.nan, 0
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else 0.0, int(arr.size)
