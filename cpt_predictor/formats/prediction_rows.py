"""The rows of a batch of predictions: one dict per pair, what every consumer writes.

:func:`prediction_rows` is the one place a :class:`~cpt_predictor.pair.pair_model.PairPrediction`
becomes rows: the predictions CSV of ``cpt-predictor predict``
(:meth:`cpt_predictor.online.offline.PredictionTable.rows`), the node's JSON document
(:func:`~cpt_predictor.formats.prediction_document.predictions_document`), its typed message,
Autoware's PredictedObjects and the markers all take them.  What a consumer asks beyond the
prediction's values, :class:`RowOptions`: the ego vehicle (its conditional fields, whether its own
decision is predicted) and the modes.  No ROS import.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from cpt_predictor.formats.modes import FrameModes, ModeOutput, frame_modes
from cpt_predictor.formats.prediction_document import EGO_FIELDS, NO_DECISION, decision_of, explanation
from cpt_predictor.pair.pair_model import value_fields

if TYPE_CHECKING:
    from cpt_predictor.pair.pair_model import PairPrediction
    from cpt_predictor.scene.reference_path import ReferencePath


@dataclass(frozen=True)
class PairKey:
    """Which pair a prediction row is about."""

    zone_id: str
    target_id: str
    interacting_id: str
    t_ms: int


@dataclass(frozen=True)
class RowOptions:
    """What a consumer's rows carry beyond the prediction's values (the defaults: ``predict``'s rows)."""

    #: The ego vehicle's object id ("" without an ego).  The conditional fields
    #: (:data:`~cpt_predictor.formats.prediction_document.EGO_FIELDS`) stay only on its pairs as the
    #: interacting vehicle: what the ego's planner asks, meaningless for others.
    ego_id: str = ""
    #: With an ego: its own decision as the target is predicted too.  If not, its pairs as the target
    #: keep p_Iy and the TTCs, but their probabilities and values are NaN, the decision
    #: ``"none"`` (:data:`~cpt_predictor.formats.prediction_document.NO_DECISION`) and they have no modes.
    predict_ego_decision: bool = True
    #: Per zone id, the path the target's modes lie on (the merging path extended along the map,
    #: :func:`~cpt_predictor.formats.modes.forecast_paths`; :func:`~cpt_predictor.formats.modes.frame_modes`);
    #: None: rows without modes.
    mode_paths: Mapping[str, ReferencePath] | None = None
    #: The modes' horizon and step (:class:`~cpt_predictor.formats.modes.ModeOutput`: the node's
    #: ``mode_horizon_s`` / ``mode_step_s``).
    mode_output: ModeOutput = ModeOutput()
    #: Each row's one-line ``explanation`` (:func:`~cpt_predictor.formats.prediction_document.explanation`).
    explanations: bool = False


def prediction_rows(keys: Sequence[PairKey], prediction: PairPrediction | None,
                    options: RowOptions | None = None, modes: FrameModes | None = None) -> list[dict[str, Any]]:
    """One row (dict) per pair of a batch: every :class:`~cpt_predictor.pair.pair_model.PairPrediction` value
    field (not the utility's outcome trajectories ``s_pass`` / ``s_yield``), then ``zone_id``, ``target_id``,
    ``interacting_id``, ``timestamp_ms`` of its key and the ``decision``; with ``options.mode_paths`` and the
    batch's forecast ``modes`` (:func:`~cpt_predictor.formats.modes.forecast_modes`), ``modes`` (a list of
    :class:`~cpt_predictor.formats.modes.Mode` with the decisions' probabilities, on the rows that have any);
    the ego's view of ``options``.

    Values are plain Python numbers (``float`` fields, ``int`` stamp), ids as the keys hold them;
    a row has every :data:`~cpt_predictor.formats.prediction_document.PAIR_FIELDS` key, so a cycle's rows
    are what :func:`~cpt_predictor.formats.prediction_document.predictions_document` takes (which writes
    ids of decimal digits as integers).  ``keys[i]`` is the key of the prediction's pair ``i``.
    """
    if prediction is None or not keys:
        return []
    options = options or RowOptions()
    ego_id = options.ego_id
    names = value_fields(prediction)
    columns = [getattr(prediction, name).tolist() for name in names]  # converted once per column
    rows = []
    for key, values in zip(keys, zip(*columns, strict=True), strict=True):
        row = dict(zip(names, values, strict=True))
        row.update(zone_id=key.zone_id, target_id=key.target_id, interacting_id=key.interacting_id,
                   timestamp_ms=key.t_ms, decision=decision_of(row["p_pass"]))
        if options.explanations:  # (with the conditional P(pass), which only the ego's pairs keep)
            row["explanation"] = explanation(row)
        if not ego_id or key.interacting_id != ego_id:
            for k in EGO_FIELDS:
                row.pop(k, None)
        rows.append(row)
    if options.mode_paths is not None and modes is not None:
        mapped = frame_modes(dict(options.mode_paths), [r["zone_id"] for r in rows], modes.s_pass, modes.s_yield,
                             prediction.p_pass, prediction.p_yield, modes.step_s, modes.d_now)
        for row, m in zip(rows, mapped, strict=True):
            if m:  # none for modes of no steps or a state that is not finite
                row["modes"] = m
    if ego_id and not options.predict_ego_decision:
        for row in rows:
            if row["target_id"] == ego_id:
                row.update(p_pass=math.nan, p_yield=math.nan, v_pass=math.nan, v_yield=math.nan,
                           decision=NO_DECISION)
                row.pop("modes", None)
                if options.explanations:
                    row["explanation"] = explanation(row)
    return rows
