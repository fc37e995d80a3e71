"""Frames: the paper's one-second windows cut from interaction cases (section IV, "Experiment").

The paper slices each pair of interacting trajectories "into frames with a fixed length using
moving windows. Each frame contains the trajectories in 1s" (67 pairs -> 2680 frames).  Here a
frame is the trailing window of ``window`` samples (default :data:`WINDOW` = 10 at 10 Hz) that
ends at one sample of the case; windows move with ``stride`` samples and end no later than the
last sample strictly before the first of the two vehicles reaches the conflict point.  A case
with M samples before the first arrival therefore gives ``(M - window) // stride + 1`` frames
(M - 9 for the defaults), none if M < window.

:class:`FrameSet` is the contract the evaluation and training code use; its fields are fixed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from cpt_predictor.pair.window import DT_MS, WINDOW

if TYPE_CHECKING:
    from cpt_predictor.data.cases import InteractionCase

_WINDOWED = ("s_T", "v_T", "s_I", "v_I", "d_I")


@dataclass(eq=False)
class FrameSet:
    """N frames of window W, as numpy arrays (the evaluation/training contract).

    * ``case_index (N,) int64``: index into the case list the frames were cut from;
    * ``t_ms (N,) int64``: timestamp of the window's last sample (the present);
    * ``s_T, v_T, s_I, v_I (N, W) float64``: Frenet s (m, negative before the conflict point)
      and speed (m/s) of the target T and the interacting vehicle I, oldest sample first;
    * ``label_pass (N,) bool``: True if T reached the conflict point first;
    * ``time_to_arrival_s (N,) float64``: seconds from the window's last sample until the
      first of the two reaches the conflict point (> 0);
    * ``stop_line_s (N,) float64``: s of the merging path's stop line (nan if none);
    * ``zone_id, file (N,) str``; ``target_id, interacting_id (N,) int64``;
    * ``d_I (N, W) float64``: I's lateral offset on its path (m, left positive; NaN if unknown), for its
      route cues (:mod:`cpt_predictor.scene.routes`).
    """

    case_index: np.ndarray
    t_ms: np.ndarray
    s_T: np.ndarray
    v_T: np.ndarray
    s_I: np.ndarray
    v_I: np.ndarray
    label_pass: np.ndarray
    time_to_arrival_s: np.ndarray
    stop_line_s: np.ndarray
    zone_id: np.ndarray
    file: np.ndarray
    target_id: np.ndarray
    interacting_id: np.ndarray
    d_I: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.case_index = np.asarray(self.case_index, dtype=np.int64).reshape(-1)
        n = self.case_index.shape[0]
        if self.d_I is None:
            self.d_I = np.full(np.shape(self.s_I), np.nan)
        for name in ("t_ms", "target_id", "interacting_id"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.int64).reshape(-1))
        for name in ("time_to_arrival_s", "stop_line_s"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64).reshape(-1))
        self.label_pass = np.asarray(self.label_pass, dtype=bool).reshape(-1)
        for name in ("zone_id", "file"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=str).reshape(-1))
        for name in _WINDOWED:
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.ndim != 2:
                raise ValueError(f"FrameSet.{name} must be 2-D (N, W), got shape {arr.shape}")
            setattr(self, name, arr)
        w = self.s_T.shape[1]
        for f in fields(self):
            arr = getattr(self, f.name)
            if arr.shape[0] != n:
                raise ValueError(f"FrameSet.{f.name} has {arr.shape[0]} rows, case_index has {n}")
            if f.name in _WINDOWED and arr.shape[1] != w:
                raise ValueError(f"FrameSet.{f.name} has window {arr.shape[1]}, s_T has {w}")

    @classmethod
    def empty(cls, window: int = WINDOW) -> FrameSet:
        """A FrameSet with no frames and window ``window``."""
        z = np.empty(0)
        zw = np.empty((0, window))
        return cls(z, z, zw, zw, zw, zw, z, z, z, np.empty(0, str), np.empty(0, str), z, z)

    def __len__(self) -> int:
        return int(self.case_index.shape[0])

    @property
    def window(self) -> int:
        """Samples per frame (W)."""
        return int(self.s_T.shape[1])

    def subset(self, index: np.ndarray | Sequence[int] | slice) -> FrameSet:
        """The frames selected by ``index`` (integer or boolean array, or slice)."""
        if not isinstance(index, slice):
            index = np.asarray(index)
            if index.dtype != bool:
                index = index.astype(np.int64)
        return FrameSet(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @classmethod
    def concat(cls, sets: Sequence[FrameSet]) -> FrameSet:
        """Frames of all ``sets`` in order (``case_index`` kept as is); empty list -> empty set.

        All sets must share the window length.
        """
        sets = list(sets)
        if not sets:
            return cls.empty()
        windows = {s.window for s in sets}
        if len(windows) > 1:
            raise ValueError(f"cannot concatenate FrameSets with different windows {sorted(windows)}")
        return cls(**{f.name: np.concatenate([getattr(s, f.name) for s in sets]) for f in fields(cls)})


def first_arrival_ms(case: InteractionCase) -> float:
    """When the first of the two vehicles of ``case`` reaches the conflict point (ms)."""
    return float(min(case.t_arrive_T_ms, case.t_arrive_I_ms))


def n_frames(n_before: int, window: int = WINDOW, stride: int = 1) -> int:
    """Frames from a case with ``n_before`` samples strictly before the first arrival."""
    return 0 if n_before < window else (n_before - window) // stride + 1


def frames_from_cases(cases: Sequence[InteractionCase], window: int = WINDOW, stride: int = 1) -> FrameSet:
    """Cut every case into trailing windows (see the module docstring).

    The case's samples must be evenly spaced (:data:`DT_MS`); ``ValueError`` names the case
    otherwise.  ``case_index`` refers to positions in ``cases``.
    """
    if window < 1 or stride < 1:
        raise ValueError(f"window and stride must be >= 1, got window={window}, stride={stride}")
    parts: dict[str, list[np.ndarray]] = {f.name: [] for f in fields(FrameSet)}
    for ci, case in enumerate(cases):
        t = np.asarray(case.t_ms, dtype=np.int64)
        if t.size > 1 and np.any(np.diff(t) != DT_MS):
            raise ValueError(
                f"case {ci} ({case.file} zone {case.zone_id} T{case.target_id}/I{case.interacting_id}): "
                f"samples not evenly spaced at {DT_MS} ms"
            )
        t_first = first_arrival_ms(case)
        m = int(np.searchsorted(t, t_first, side="left"))  # samples with t < t_first
        k = n_frames(m, window, stride)
        if k == 0:
            continue
        ends = window - 1 + stride * np.arange(k)
        rows = ends[:, None] + np.arange(-window + 1, 1)[None, :]
        for name in _WINDOWED:
            parts[name].append(np.asarray(getattr(case, name), dtype=np.float64)[rows])
        parts["case_index"].append(np.full(k, ci, dtype=np.int64))
        parts["t_ms"].append(t[ends])
        parts["label_pass"].append(np.full(k, bool(case.label_pass)))
        parts["time_to_arrival_s"].append((t_first - t[ends]) / 1000.0)
        parts["stop_line_s"].append(np.full(k, np.nan if case.stop_line_s is None else float(case.stop_line_s)))
        parts["zone_id"].append(np.full(k, str(case.zone_id)))
        parts["file"].append(np.full(k, str(case.file)))
        parts["target_id"].append(np.full(k, case.target_id, dtype=np.int64))
        parts["interacting_id"].append(np.full(k, case.interacting_id, dtype=np.int64))
    if not parts["case_index"]:
        return FrameSet.empty(window)
    return FrameSet(**{name: np.concatenate(chunks) for name, chunks in parts.items()})
