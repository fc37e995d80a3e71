"""Train/test splits for the paper's two experiments (section IV, "Experiment").

* Experiment 1 (the honest protocol): split by pair -- every frame of an interaction case is on
  the same side.  :func:`split_by_pair` gives seeded k-fold splits of case indices (k = 5 is the
  paper's 80 % / 20 %); :func:`case_split_to_frames` maps them to frame indices.
* Experiment 2: shuffle all frames and hold out a fraction (:func:`split_shuffled_frames`);
  neighbouring windows of one pair then leak into training (docs/model.md, point 6).

Group ids: a target usually forms two cases (the vehicle it yielded to and the one it passed,
see :mod:`cpt_predictor.data.cases`).  :func:`case_groups` returns ids per pair
(``by="pair"``) or per target vehicle (``by="target"``); passing the latter to
:func:`split_by_pair` keeps all cases of one target vehicle in one fold.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cpt_predictor.data.cases import InteractionCase
    from cpt_predictor.data.frames import FrameSet

Split = tuple[np.ndarray, np.ndarray]


def case_groups(cases: Sequence[InteractionCase], by: str = "pair") -> list[tuple]:
    """Group id of each case.

    ``(file, zone_id, target_id, interacting_id)`` for ``by="pair"``, ``(file, target_id)`` for
    ``by="target"``.
    """
    if by == "pair":
        return [(c.file, str(c.zone_id), int(c.target_id), int(c.interacting_id)) for c in cases]
    if by == "target":
        return [(c.file, int(c.target_id)) for c in cases]
    raise ValueError(f"by must be 'pair' or 'target', got {by!r}")


def _group_index(ids: int | Sequence[Hashable] | np.ndarray) -> tuple[np.ndarray, int]:
    """Per case, the index of its group in a canonical (sorted) order; and the group count."""
    if isinstance(ids, (int, np.integer)):
        if ids < 0:
            raise ValueError(f"number of cases must be >= 0, got {ids}")
        return np.arange(int(ids), dtype=np.int64), int(ids)
    items = list(ids.tolist() if isinstance(ids, np.ndarray) else ids)
    uniq = list(dict.fromkeys(items))
    try:
        uniq = sorted(uniq)
    except TypeError:
        uniq = sorted(uniq, key=repr)
    pos = {g: i for i, g in enumerate(uniq)}
    return np.array([pos[g] for g in items], dtype=np.int64), len(uniq)


def split_by_pair(cases: int | Sequence[Hashable] | np.ndarray, k: int = 5, seed: int = 0) -> list[Split]:
    """Seeded k-fold split of cases by group (experiment 1).

    ``cases`` is the number of cases (each its own pair) or one hashable id per case (cases with
    equal ids, e.g. from :func:`case_groups`, stay together).  Groups are shuffled with
    ``numpy.random.default_rng(seed)`` and dealt into k folds of near-equal group counts; the
    result does not depend on the order of the ids.  Returns k ``(train_case_idx, test_case_idx)``
    pairs of sorted int64 arrays; every case is in exactly one test fold.
    """
    group, n_groups = _group_index(cases)
    if not 2 <= k <= max(n_groups, 0):
        raise ValueError(f"k must be between 2 and the number of pairs ({n_groups}), got {k}")
    order = np.random.default_rng(seed).permutation(n_groups)
    fold_of_group = np.empty(n_groups, dtype=np.int64)
    for f, chunk in enumerate(np.array_split(order, k)):
        fold_of_group[chunk] = f
    fold = fold_of_group[group]
    return [(np.flatnonzero(fold != f), np.flatnonzero(fold == f)) for f in range(k)]


def split_pairs_holdout(
    cases: int | Sequence[Hashable] | np.ndarray, test_fraction: float = 0.2, seed: int = 0
) -> Split:
    """One seeded train/test split of cases by group.

    ``round(test_fraction * groups)`` groups (at least 1) are held out.  Returns
    ``(train_case_idx, test_case_idx)``.
    """
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    group, n_groups = _group_index(cases)
    if n_groups < 2:
        raise ValueError(f"need at least 2 pairs to split, got {n_groups}")
    n_test = min(max(1, round(test_fraction * n_groups)), n_groups - 1)
    test_groups = np.random.default_rng(seed).permutation(n_groups)[:n_test]
    is_test = np.isin(group, test_groups)
    return np.flatnonzero(~is_test), np.flatnonzero(is_test)


def split_shuffled_frames(n_frames: int, test_fraction: float = 0.2, seed: int = 0) -> Split:
    """Experiment 2: shuffle all frames and hold out ``round(test_fraction * n_frames)``.

    Returns ``(train_frame_idx, test_frame_idx)``, sorted int64 arrays.
    """
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    if n_frames < 2:
        raise ValueError(f"need at least 2 frames to split, got {n_frames}")
    n_test = min(max(1, round(test_fraction * n_frames)), n_frames - 1)
    perm = np.random.default_rng(seed).permutation(n_frames)
    return np.sort(perm[n_test:]), np.sort(perm[:n_test])


def frames_of_cases(frames: FrameSet, case_idx: np.ndarray | Sequence[int]) -> np.ndarray:
    """Indices (sorted) of the frames cut from the cases ``case_idx``."""
    return np.flatnonzero(np.isin(frames.case_index, np.asarray(case_idx, dtype=np.int64)))


def case_split_to_frames(frames: FrameSet, split: Split) -> Split:
    """Map one ``(train_case_idx, test_case_idx)`` split to frame indices."""
    train, test = split
    return frames_of_cases(frames, train), frames_of_cases(frames, test)


def case_splits_to_frames(frames: FrameSet, splits: Sequence[Split]) -> list[Split]:
    """Map k case splits (e.g. from :func:`split_by_pair`) to frame indices."""
    return [case_split_to_frames(frames, s) for s in splits]
