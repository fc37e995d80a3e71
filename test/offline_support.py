"""Helpers of the offline tests: a whole track table replayed at once, and predictions in batches of a size.

The package predicts a track file with :func:`cpt_predictor.online.offline.predict_tracks` (frames grouped
into tasks as the replay goes on); these give the tests the pieces separately, to compare batchings and
the node with the core frame by frame.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor

from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.formats.prediction_rows import PairKey
from cpt_predictor.model.model_file import ModelFile
from cpt_predictor.online.offline import BATCH, replayed_frames
from cpt_predictor.online.predictor import PredictorConfig
from cpt_predictor.online.scene_predictor import predictor_for_zones
from cpt_predictor.pair.pair_model import PairInputs, PairPrediction, PairWindows, pair_inputs, predict_from_inputs
from cpt_predictor.scene.conflicts import ConflictZone


def replay_tracks(
    zones: Sequence[ConflictZone], tracks: TrackTable, config: PredictorConfig | None = None
) -> tuple[list[PairKey], PairWindows | None, int, Counter[str]]:
    """All frames of :func:`~cpt_predictor.online.offline.replayed_frames` at once:
    (keys, windows, frames, rejected)."""
    keys: list[PairKey] = []
    parts: list[PairWindows] = []
    n_frames = 0
    predictor = predictor_for_zones(zones, config)
    for _, frame_keys, windows in replayed_frames(predictor, zones, tracks):
        n_frames += 1
        if windows is not None:
            keys.extend(frame_keys)
            parts.append(windows)
    return keys, (PairWindows.concat(parts) if parts else None), n_frames, predictor.rejected


def window_batches(windows: PairWindows, batch: int = BATCH) -> Iterator[PairWindows]:
    """``windows`` in consecutive slices of at most ``batch`` pairs."""
    if batch < 1:
        raise ValueError(f"batch = {batch!r} must be >= 1")
    n = len(windows)
    for a in range(0, n, batch):
        yield windows.subset(slice(a, min(n, a + batch)))


def predict_batches(
    windows: PairWindows, model: ModelFile, executor: Executor | None = None, batch: int = BATCH
) -> PairPrediction:
    """:func:`~cpt_predictor.pair.pair_model.predict_windows` of all pairs, the utilities in batches of ``batch``
    (one task each on ``executor`` if given, e.g. :func:`cpt_predictor.training.make_executor`)."""
    parts = list(window_batches(windows, batch))
    if executor is None:
        inputs = [pair_inputs(w, model.utility) for w in parts]
    else:
        inputs = [f.result() for f in [executor.submit(pair_inputs, w, model.utility) for w in parts]]
    return predict_from_inputs(PairInputs.concat(inputs), model.cpt, model.interaction, model.route)
