"""The rows of one assembled frame, as the node publishes them (no ROS import).

A frame's pairs are predicted in their stream (:class:`~cpt_predictor.online.warm_starts.StreamPredictor`:
warm-started from the previous frame, the state ``predict`` keeps too), the modes, if asked, are forecast
from the pairs' windows with each target's lateral offset at its present position
(:func:`~cpt_predictor.formats.modes.forecast_modes`, as ``predict --trajectories``), and
:func:`~cpt_predictor.formats.prediction_rows.prediction_rows` makes the rows (the one builder of
``predict``'s rows too).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from cpt_predictor.formats.modes import forecast_modes
from cpt_predictor.formats.prediction_rows import RowOptions, prediction_rows
from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.model.model_file import ModelFile
from cpt_predictor.online.predictor import FrameResult
from cpt_predictor.online.warm_starts import StreamPredictor


def frame_rows(stream: StreamPredictor, stamp_ms: int, result: FrameResult | None,
               states: Mapping[str, ObjectState], model: ModelFile, options: RowOptions) -> list[dict[str, Any]]:
    """The prediction rows of frame ``stamp_ms``'s pairs (``result``: the predictor's; None if it failed).

    Every frame, with pairs or not, goes through ``stream``: it is the previous frame of the next (the
    warm starts' rule).  ``states``: the frame's observations, by object id (the targets' positions).
    """
    pred = stream.predict(stamp_ms, result.keys if result is not None else [],
                          result.windows if result is not None else None, model)
    if pred is None or result is None or result.windows is None:
        return []
    modes = None
    if options.mode_paths is not None:  # the forecasts from the target's present state and position
        xy = [(s.x, s.y) if (s := states.get(k.target_id)) is not None else (math.nan, math.nan)
              for k in result.keys]
        modes = forecast_modes(result.windows, model, options.mode_output, options.mode_paths,
                               [k.zone_id for k in result.keys], np.array(xy, dtype=float).reshape(-1, 2))
    return prediction_rows(result.keys, pred, options, modes)
