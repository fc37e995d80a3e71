"""Scores by time to the first passage: the tables of the honest protocol (:mod:`cpt_predictor.evaluation.nested`).

Every table puts several models side by side on the same frames: accuracy / log loss per row, and the share
of frames that give the true outcome a probability below :data:`CERTAIN_MISTAKE` (a near-certain mistake).
Rows are lead-time bins (seconds from the frame until the first of the two vehicles reaches the conflict
point), all frames, and masks such as "at least 2 s before, T before its line".  :func:`per_pair_table` takes
one frame per pair at a given lead time, so that every pair counts once, with percentile bootstrap intervals
over pairs (Efron & Tibshirani 1993).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from cpt_predictor.evaluation.metrics import DEFAULT_TIME_EDGES_S, log_loss, success_rate

#: A prediction gives the true outcome less than this: a near-certain mistake.
CERTAIN_MISTAKE = 0.01
#: Lead times (s) of the per-pair table.
PAIR_LEAD_TIMES_S = (1.0, 2.0, 3.0, 4.0)
#: A pair's frame at lead time t is its frame closest to t, at most this far from it (s).
PAIR_LEAD_TOLERANCE_S = 0.05


def p_true(y: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The probability each prediction gives the observed outcome."""
    return np.where(np.asarray(y, dtype=bool), p, 1.0 - np.asarray(p, dtype=float))


def certain_mistakes(y: np.ndarray, p: np.ndarray) -> float:
    """The share of frames whose true outcome got a probability below :data:`CERTAIN_MISTAKE`."""
    return float(np.mean(p_true(y, p) < CERTAIN_MISTAKE)) if len(y) else math.nan


def lead_time_rows(tta: np.ndarray, edges: Sequence[float] = DEFAULT_TIME_EDGES_S) -> list[tuple[str, np.ndarray]]:
    """(label, mask) of each lead-time bin [a, b) (the last one ">= a s")."""
    rows = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        label = f">= {a:g} s" if math.isinf(b) else f"{a:g}-{b:g} s"
        rows.append((label, (tta >= a) & (tta < b)))
    return rows


def _cell(y: np.ndarray, p: np.ndarray) -> str:
    if len(y) == 0:
        return "-"
    return f"{success_rate(y, p):.3f} / {log_loss(y, p):.3f} / {100 * certain_mistakes(y, p):.2f} %"


def score_table(y: np.ndarray, predictions: Mapping[str, np.ndarray], rows: Sequence[tuple[str, np.ndarray]],
                title: str = "frames") -> list[str]:
    """Markdown table: one row per (label, mask), one column per model: accuracy / log loss / p(true) < 0.01."""
    names = list(predictions)
    lines = [f"| {title} | frames | " + " | ".join(names) + " |",
             "| --- | ---: |" + " --- |" * len(names)]
    for label, mask in rows:
        mask = np.asarray(mask, dtype=bool)
        cells = [_cell(y[mask], predictions[n][mask]) for n in names]
        lines.append(f"| {label} | {int(mask.sum())} | " + " | ".join(cells) + " |")
    return lines


def frames_at_lead_time(pair_codes: np.ndarray, tta: np.ndarray, lead_s: float,
                        tolerance_s: float = PAIR_LEAD_TOLERANCE_S) -> np.ndarray:
    """Indices of one frame per pair: the pair's frame closest to ``lead_s`` before the first passage."""
    off = np.abs(np.asarray(tta, dtype=float) - lead_s)
    ok = np.flatnonzero(off <= tolerance_s)
    if ok.size == 0:
        return ok
    order = ok[np.lexsort((off[ok], pair_codes[ok]))]
    _, first = np.unique(pair_codes[order], return_index=True)
    return np.sort(order[first])


def bootstrap_interval(y: np.ndarray, p: np.ndarray, n_boot: int = 1000, seed: int = 0,
                       level: float = 0.95) -> tuple[tuple[float, float], tuple[float, float]]:
    """Percentile intervals of (accuracy, log loss) over ``n_boot`` resamples of the items (one frame per pair)."""
    rng = np.random.default_rng(seed)
    y = np.asarray(y, dtype=float)
    pt = np.clip(p_true(y, p), 1e-15, 1.0)
    correct = ((np.asarray(p) > 0.5) == (y > 0.5)).astype(float)
    nll = -np.log(pt)
    idx = rng.integers(0, len(y), size=(n_boot, len(y)))
    acc, ll = correct[idx].mean(axis=1), nll[idx].mean(axis=1)
    lo, hi = 50 * (1 - level), 50 * (1 + level)
    return (float(np.percentile(acc, lo)), float(np.percentile(acc, hi))), \
        (float(np.percentile(ll, lo)), float(np.percentile(ll, hi)))


def per_pair_table(y: np.ndarray, predictions: Mapping[str, np.ndarray], pair_codes: np.ndarray, tta: np.ndarray,
                   lead_times: Sequence[float] = PAIR_LEAD_TIMES_S, n_boot: int = 1000, seed: int = 0) -> list[str]:
    """Markdown table: per lead time, one frame per pair; accuracy and log loss [95 % bootstrap over pairs]."""
    names = list(predictions)
    lines = ["| before the first passage | pairs | " + " | ".join(names) + " |",
             "| --- | ---: |" + " --- |" * len(names)]
    for t in lead_times:
        idx = frames_at_lead_time(pair_codes, tta, t)
        cells = []
        for n in names:
            if idx.size == 0:
                cells.append("-")
                continue
            (a0, a1), (l0, l1) = bootstrap_interval(y[idx], predictions[n][idx], n_boot, seed)
            cells.append(f"{success_rate(y[idx], predictions[n][idx]):.3f} [{a0:.3f}, {a1:.3f}] / "
                         f"{log_loss(y[idx], predictions[n][idx]):.3f} [{l0:.3f}, {l1:.3f}]")
        lines.append(f"| {t:g} s | {idx.size} | " + " | ".join(cells) + " |")
    return lines
