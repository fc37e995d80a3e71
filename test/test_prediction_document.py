"""Prediction rows: one builder for the node's document and the offline table."""

import json
from dataclasses import fields

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.formats.prediction_document import (
    FLOAT_FIELDS,
    PAIR_FIELDS,
    PredictionDocumentError,
    decision_label,
    decision_of,
    parse_predictions_document,
    predictions_document,
)
from cpt_predictor.formats.prediction_rows import PairKey, RowOptions, prediction_rows
from cpt_predictor.pair.pair_model import MODE_FIELDS, PairPrediction

NAMES = [f.name for f in fields(PairPrediction) if f.name not in MODE_FIELDS]  # the modes are not row values


def _prediction(p_pass):
    p_pass = np.asarray(p_pass, dtype=float)
    n = len(p_pass)
    values = {name: np.arange(n, dtype=float) + 10.0 * k for k, name in enumerate(NAMES)}
    values["p_pass"], values["p_yield"] = p_pass, 1.0 - p_pass
    values["ttc_interacting"][0] = np.inf
    return PairPrediction(**values)


KEYS = [PairKey("ft_entry_2", "12", "7", 1200), PairKey("ft_entry_2", "13", "7", 1200),
        PairKey("rule_5", "14", "9", 1200), PairKey("rule_5", "15", "9", 1200)]


def test_rows_have_every_prediction_field_then_the_key_and_the_decision():
    pred = _prediction([0.8, 0.5, 0.4999, np.nan])
    rows = prediction_rows(KEYS, pred)
    assert len(rows) == 4
    for i, (row, key) in enumerate(zip(rows, KEYS, strict=True)):
        # the conditional probabilities only where the interacting vehicle is the ego (none here)
        assert list(row) == [*(n for n in NAMES if not n.startswith("p_pass_if_ego")), "zone_id", "target_id",
                             "interacting_id", "timestamp_ms", "decision"]
        assert set(PAIR_FIELDS) <= set(row)
        assert (row["zone_id"], row["target_id"], row["interacting_id"]) == (key.zone_id, key.target_id,
                                                                                key.interacting_id)
        assert type(row["timestamp_ms"]) is int and row["timestamp_ms"] == key.t_ms
        assert all(type(row[name]) is float for name in NAMES if name in row)
        assert {k: v for k, v in row.items() if k in NAMES and not np.isnan(v)} == {
            k: v for k, v in pred.row(i).items() if not np.isnan(v) and k in row}
    assert [r["decision"] for r in rows] == ["pass", "pass", "yield", "yield"]
    assert prediction_rows(KEYS[:0], pred.subset(slice(0, 0))) == [] and prediction_rows(KEYS, None) == []


def test_rows_are_a_cycles_document_pairs():
    rows = prediction_rows(KEYS, _prediction([0.8, 0.5, 0.2, 0.9]))
    doc = parse_predictions_document(predictions_document(1.2, rows))
    assert [(p["target_id"], p["interacting_id"]) for p in doc["pairs"]] == [(12, 7), (13, 7), (14, 9), (15, 9)]
    assert [list(p) for p in doc["pairs"]] == [list(PAIR_FIELDS)] * 4
    assert doc["pairs"][0]["ttc_interacting"] is None
    assert [p["p_pass"] for p in doc["pairs"]] == [0.8, 0.5, 0.2, 0.9]
    assert all(p[k] == r[k] for p, r in zip(doc["pairs"][1:], rows[1:], strict=True) for k in FLOAT_FIELDS)
    # the ids as the document writes them (integers) give the same text
    as_ints = [{**r, "target_id": int(r["target_id"]), "interacting_id": int(r["interacting_id"])} for r in rows]
    assert predictions_document(1.2, as_ints) == predictions_document(1.2, rows)


def test_decision_rule_and_label():
    assert [decision_of(p) for p in (1.0, 0.5, 0.49, 0.0, float("nan"))] == ["pass", "pass", "yield", "yield", "yield"]
    assert [decision_label(d) for d in ("pass", "yield")] == ["PASS", "yield"]


def test_ids_of_digits_are_integers_and_any_other_id_a_string():
    """A per-object topic's ``car7`` (or a non-ASCII id) must not cost the frame: it travels as a string."""
    from cpt_predictor.formats.prediction_document import parse_predictions_document, predictions_document

    base = {"zone_id": "z", "timestamp_ms": 100, "decision": "pass",
            **{k: 0.5 for k in ("p_pass", "p_yield", "v_pass", "v_yield", "p_interacting_yields", "ttc_target",
                                "ttc_interacting", "s_target", "s_interacting")}}
    doc = parse_predictions_document(predictions_document(
        0.1, [{**base, "target_id": "12", "interacting_id": "car7"},
              {**base, "target_id": "\u00e9\u4e2d", "interacting_id": "\u0663"},
              {**base, "target_id": "0" * 31 + "3", "interacting_id": "0"}]))
    assert [(p["target_id"], p["interacting_id"]) for p in doc["pairs"]] == [
        (12, "car7"), ("\u00e9\u4e2d", "\u0663"), ("0" * 31 + "3", 0)]  # a UUID's hex keeps its zeros


def test_the_conditional_probabilities_are_in_the_ego_rows_and_documents_only():
    from cpt_predictor.formats.prediction_document import EGO_FIELDS

    rows = prediction_rows(KEYS, _prediction([0.8, 0.5, 0.2, 0.9]), RowOptions(ego_id="7"))
    assert [all(k in r for k in EGO_FIELDS) for r in rows] == [True, True, False, False]
    doc = parse_predictions_document(predictions_document(1.2, rows))
    assert [all(k in p for k in EGO_FIELDS) for p in doc["pairs"]] == [True, True, False, False]
    assert all(p[k] == r[k] for p, r in zip(doc["pairs"][:2], rows[:2], strict=True) for k in EGO_FIELDS)


def test_version_2_carries_the_modes_and_reads_version_1():
    from cpt_predictor.formats.modes import Mode
    from cpt_predictor.formats.prediction_document import VERSION

    rows = prediction_rows(KEYS[:1], _prediction([0.8]))
    rows[0]["modes"] = [Mode("pass", 0.8, 0.1, (1.0, 2.0), (10.0, 11.0), (5.0, 5.5), (0.0, 0.1)),
                        Mode("yield", 0.2, 0.1, (0.5, 0.8), (9.5, 9.8), (5.0, 5.1), (0.0, 0.0))]
    doc = parse_predictions_document(predictions_document(1.2, rows))
    assert doc["version"] == VERSION == 2
    assert doc["pairs"][0]["modes"][1] == {"decision": "yield", "probability": 0.2, "dt": 0.1, "x": [9.5, 9.8],
                                           "y": [5.0, 5.1], "s": [0.5, 0.8]}
    old = json.loads(predictions_document(1.2, prediction_rows(KEYS[:1], _prediction([0.8]))))
    old["version"] = 1
    assert parse_predictions_document(json.dumps(old))["pairs"][0]["p_pass"] == 0.8
    bad = json.loads(predictions_document(1.2, rows))
    bad["pairs"][0]["modes"][0]["x"] = [1.0]
    with pytest.raises(PredictionDocumentError, match="one value per step"):
        parse_predictions_document(json.dumps(bad))


def test_the_explanation_names_the_two_prospects_p_iy_and_what_decided():
    from cpt_predictor.formats.prediction_document import explanation, predictions_table

    base = {"p_pass": 0.8, "v_pass": -40.67, "v_yield": -66.41, "p_interacting_yields": 0.4,
            "p_pass_if_ego_yields": 0.99, "p_pass_if_ego_continues": 0.03}
    text = explanation(base)
    assert text == ("PASS 0.80: V(pass) -40.67 > V(yield) -66.41, p_Iy 0.40; it passes only if I yields "
                    "(P(pass) 0.99 if I yields, 0.03 if not): the belief p_Iy decided")
    assert explanation({**base, "p_pass_if_ego_continues": 0.6}).endswith("passes whatever I does "
                                                                            "(P(pass) 0.99 if I yields, 0.60 if not): "
                                                                            "the outcomes decided")
    assert "it yields whatever I does" in explanation({**base, "p_pass": 0.1, "p_pass_if_ego_yields": 0.2})
    assert "not predicted" in explanation({**base, "p_pass": float("nan")})  # the ego's own decision
    assert explanation({"p_pass": 0.3, "v_pass": 1.0, "v_yield": 2.0, "p_interacting_yields": 0.5}) == (
        "yield 0.30: V(pass) 1.00 < V(yield) 2.00, p_Iy 0.50")  # without the conditional P(pass)
    doc = {"stamp": 1.0, "frame_id": "map", "pairs": [{"zone_id": "z", "target_id": 1, "interacting_id": 2,
                                                      "timestamp_ms": 1000, "decision": "pass", "explanation": text,
                                                      **{k: base.get(k) for k in FLOAT_FIELDS}}]}
    lines = predictions_table(doc, explain=True)
    assert lines[-1] == f"    1 vs 2: {text}" and len(predictions_table(doc)) == len(lines) - 1


def _json_text(stamp, rows):
    """The document as ``json.dumps`` writes it, every mode as its dict (the writer's general path)."""
    return predictions_document(stamp, [{**r, "modes": [m._asdict() for m in r["modes"]]} if r.get("modes") else r
                                        for r in rows])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(st.integers(-9_999_999_999, 9_999_999_999) | st.sampled_from([0, 1, -1, 10, 1000, -1000]),
                         max_size=40), max_size=12),
       st.booleans())
def test_the_modes_numbers_are_written_as_json_writes_them(millimetres, negative_zero):
    """The document's fast writer of the modes' numbers (multiples of 1 mm, written at once) gives json's text."""
    from cpt_predictor.formats.prediction_document import _number_texts

    arrays = [[k / 1000.0 for k in a] for a in millimetres]
    if negative_zero and arrays:
        arrays[0] = [-0.0, *arrays[0]]
    assert _number_texts(arrays) == [json.dumps(a, separators=(",", ":"))[1:-1] for a in arrays]


def test_numbers_not_in_millimetres_go_to_json():
    from cpt_predictor.formats.prediction_document import _number_texts

    assert _number_texts([[1.0, 2.5], [0.1234]]) is None
    assert _number_texts([[float("nan")]]) is None and _number_texts([[1e7]]) is None
    assert _number_texts([[], [0.001, -12.5]]) == ["", "0.001,-12.5"]


def test_a_document_with_modes_is_jsons_text_byte_for_byte():
    """Real modes (rounded to mm by frame_modes), an explanation, the ego's fields, a mode of other numbers."""
    from cpt_predictor.formats.modes import Mode

    rows = prediction_rows(KEYS, _prediction([0.8, 0.5, 0.2, 0.9]), RowOptions(ego_id="7", explanations=True))
    rng = np.random.default_rng(3)
    for row in rows[:3]:
        s, x, y = (tuple(np.round(rng.uniform(-150, 150, 30), 3).tolist()) for _ in range(3))
        row["modes"] = [Mode("pass", row["p_pass"], 0.5, s, x, y, (0.0,) * 30),
                        Mode("yield", 1.0 - row["p_pass"], 0.5, s[::-1], (-0.0,) * 30, y, (0.0,) * 30)]
    text = predictions_document(12.3, rows)
    assert text == _json_text(12.3, rows)
    assert parse_predictions_document(text)["pairs"][1]["modes"][1]["x"] == [0.0] * 30
    rows[1]["zone_id"] = "\x00"  # a string of the document that is the fast writer's mark for the modes
    assert predictions_document(12.3, rows) == _json_text(12.3, rows)
    rows[2]["modes"][0] = Mode("pass", 0.2, 0.5, (0.12345,), (1.0,), (2.0,), (0.0,))  # not mm: json writes all
    assert predictions_document(12.3, rows) == _json_text(12.3, rows)
    rows[2]["modes"][0] = Mode("pass", 0.2, 0.5, (float("nan"),), (1.0,), (2.0,), (0.0,))
    with pytest.raises(ValueError):
        predictions_document(12.3, rows)
