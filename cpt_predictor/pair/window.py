"""The model's input window: the trailing :data:`WINDOW` samples of a pair, :data:`DT_MS` apart.

The paper cuts its pairs into frames of 1 s (section IV, "Experiment"); the INTERACTION recordings
are sampled at 10 Hz.  One source for both numbers: the training frames (:mod:`cpt_predictor.data.frames`),
the interaction cases, the online predictor's defaults (:class:`~cpt_predictor.online.predictor.PredictorConfig`,
so the node's ``history_s`` / ``dt_s``), the synthetic scenarios and the map check all use them.
"""

from __future__ import annotations

#: Samples per window: 1 s at 10 Hz.
WINDOW = 10
#: Sampling period (ms) of the INTERACTION recordings and of the model's windows.
DT_MS = 100
