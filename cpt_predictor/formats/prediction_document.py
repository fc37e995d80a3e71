"""The predictions document: one JSON object per prediction cycle, as the node publishes it.

Transport: ``std_msgs/msg/String`` on the node's ``~/predictions`` (``/cpt_predictor/predictions``),
reliable QoS.  The ``data`` field holds one JSON object (UTF-8, no NaN/Infinity literals)::

    {"schema": "cpt_predictor/predictions", "version": 2,
     "stamp": 12.3,            # float seconds of the cycle (ROS time; = timestamp_ms / 1000)
     "frame_id": "map",
     "pairs": [{"zone_id": ..., "target_id": 12, "interacting_id": 7, "timestamp_ms": 12300,
                "p_pass": 0.81, "p_yield": 0.19, "v_pass": 1.2, "v_yield": 0.4,
                "p_interacting_yields": 0.6, "ttc_target": 2.1, "ttc_interacting": 3.4,
                "s_target": -8.0, "s_interacting": -15.2, "decision": "pass"}, ...]}

Per pair (the columns of ``cpt-predictor predict`` plus the decision): ``zone_id`` (string or
integer, the conflict zone), ``target_id`` / ``interacting_id`` (the object ids of the merging
target T and the interacting vehicle I: integers for ids of decimal digits, the INTERACTION track
ids; strings for any other id, e.g. ``car7`` from a per-object topic), ``timestamp_ms`` (integer,
the observation time), ``p_pass`` / ``p_yield`` (probabilities, eq. ``soft-max-1/2``), ``v_pass`` /
``v_yield`` (prospect values, eq. ``CPT``), ``p_interacting_yields`` (p_Iy, eq.
``probability_approximation``), ``ttc_target`` / ``ttc_interacting`` (s, eq. ``TTC_cal``),
``s_target`` / ``s_interacting`` (signed arc length to the conflict point, m, negative before it)
and ``decision`` (``"pass"`` or ``"yield"``; ``"none"`` for a pair whose target is the ego vehicle
when the node does not predict the ego's own decision: then its probabilities and values are
``null``). Pairs whose interacting vehicle is the ego also carry ``p_pass_if_ego_yields`` and
``p_pass_if_ego_continues`` (P(pass) with the belief p_Iy fixed to 1 and 0); without an ego no
document has them or ``"none"``.
Real-valued fields are numbers, or ``null`` where a value is not finite. Readers ignore keys they do
not know (later versions may add some).

Optional per pair (``publish_explanations``): ``explanation``, one line a person can read (:func:`explanation`:
the two prospects, p_Iy and what decided), e.g. ``PASS 0.57: V(pass) 12.74 [13.10 if I yields
(p_Iy 0.04), 12.70 if not] > V(yield) 12.47; passing is better even if I does not yield``.

Version 2 (this writer) adds to version 1: ``modes`` per pair, the target's two predicted
trajectories (``decision``, ``probability``, ``dt`` and per step k = 1..N at t + k dt the map
``x``, ``y`` and the path's ``s``; :mod:`cpt_predictor.formats.modes`), the ego fields and
``"none"`` above, and string ids.  This reader reads both versions.  A version-1 reader (one that
checks ``version == 1``, as this module did) refuses a version-2 document with "unsupported version
2"; one that does not check the version sees every version-1 key with its old meaning and ignores
the new ones.

No ROS import: the node builds its rows with :func:`~cpt_predictor.formats.prediction_rows.prediction_rows`
and the document with :func:`predictions_document`; ``cpt-predictor echo`` and tests read them with
:func:`parse_predictions_document`.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

SCHEMA = "cpt_predictor/predictions"
VERSION = 2
#: Versions this reader reads: 1 (no modes, no ego fields, integer ids) is a subset of 2.
READABLE_VERSIONS = (1, 2)
INT_FIELDS = ("target_id", "interacting_id", "timestamp_ms")
#: Object ids: integers when they are decimal digits, else strings.
ID_FIELDS = ("target_id", "interacting_id")
#: The prediction's values per pair, in order: the document's real-valued fields and the value
#: columns of ``cpt-predictor predict`` (:data:`cpt_predictor.online.offline.CSV_COLUMNS`).
FLOAT_FIELDS = (
    "p_pass",
    "p_yield",
    "v_pass",
    "v_yield",
    "p_interacting_yields",
    "ttc_target",
    "ttc_interacting",
    "s_target",
    "s_interacting",
)
#: Every field of a pair, in document order.
PAIR_FIELDS = ("zone_id", *INT_FIELDS, *FLOAT_FIELDS, "decision")
#: The decision of a pair whose target is the ego vehicle when the node does not predict the ego's own
#: decision (``predict_ego_decision: false``): its probabilities and values are null.
NO_DECISION = "none"
DECISIONS = ("pass", "yield", NO_DECISION)
#: Optional per pair: P(pass) if the ego (the interacting vehicle) yields / continues; present only on
#: pairs whose interacting vehicle is the ego (docs/model.md, "Conditional predictions").
EGO_FIELDS = ("p_pass_if_ego_yields", "p_pass_if_ego_continues")


def decision_of(p_pass: float) -> str:
    """The decision of a pair: ``"pass"`` if ``p_pass >= 0.5``, else ``"yield"`` (also for NaN)."""
    return "pass" if p_pass >= 0.5 else "yield"


def decision_label(decision: str) -> str:
    """A decision as tables show it: ``PASS`` in capitals (easy to spot), ``yield`` as is."""
    return decision.upper() if decision == "pass" else decision


class PredictionDocumentError(ValueError):
    """A predictions document that does not follow the schema (the message names the key)."""


def _number_or_null(value: Any) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def predictions_document(stamp: float, pairs: Sequence[Mapping[str, Any]], frame_id: str = "map") -> str:
    """The JSON text of one cycle's document; every pair must have all :data:`PAIR_FIELDS`.

    Non-finite floats become ``null``; KeyError/ValueError name the pair and field that is wrong.
    The text is ``json.dumps`` of the document (compact separators) byte for byte; the modes' numbers
    (most of a document: 30 steps x 3 coordinates x 2 modes per pair) are written by :func:`_number_texts`,
    all of a frame at once, when every one of them is a multiple of 1 mm (the modes' rounding,
    :data:`~cpt_predictor.formats.modes.POSITION_DECIMALS`), else by ``json``.
    """
    out = []
    modes_of: list[list[Any]] = []
    explanations: list[str | None] = []
    isfinite = math.isfinite
    for i, pair in enumerate(pairs):
        if not _PAIR_KEYS <= pair.keys():
            raise KeyError(f"pair {i}: missing {', '.join(k for k in PAIR_FIELDS if k not in pair)}")
        zone = pair["zone_id"]
        item: dict[str, Any] = {"zone_id": zone if isinstance(zone, int) else str(zone),
                                "target_id": _id_value(pair["target_id"]),
                                "interacting_id": _id_value(pair["interacting_id"]),
                                "timestamp_ms": int(pair["timestamp_ms"])}
        for k in FLOAT_FIELDS:
            v = float(pair[k])
            item[k] = v if isfinite(v) else None
        decision = pair["decision"]
        if decision not in DECISIONS:
            raise ValueError(f"pair {i}: decision must be one of {DECISIONS}, got {decision!r}")
        item["decision"] = str(decision)
        if _EGO_KEYS <= pair.keys():
            for k in EGO_FIELDS:
                v = float(pair[k])
                item[k] = v if isfinite(v) else None
        out.append(item)
        modes_of.append(list(pair.get("modes") or ()))
        explanations.append(str(pair["explanation"]) if pair.get("explanation") else None)
    head = {"schema": SCHEMA, "version": VERSION, "stamp": float(stamp), "frame_id": str(frame_id)}
    text = _fast_document(head, out, modes_of, explanations)
    if text is not None:
        return text
    for item, modes, expl in zip(out, modes_of, explanations, strict=True):
        item.pop("modes", None)
        item.pop("explanation", None)
        if modes:
            item["modes"] = [_mode_item(m) for m in modes]
        if expl is not None:
            item["explanation"] = expl
    return json.dumps({**head, "pairs": out}, separators=(",", ":"), allow_nan=False)


#: ``json.dumps(value, separators=(",", ":"), allow_nan=False)``, without a new encoder per call.
_dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
_PAIR_KEYS = frozenset(PAIR_FIELDS)
_EGO_KEYS = frozenset(EGO_FIELDS)
#: What :func:`_fast_document` puts where a pair's modes go, and its JSON text: written by ``json`` with the rest
#: of the document at once, then replaced by the modes' texts (a NUL: no other string of a document has it alone;
#: the text is used only if it holds exactly as many as there are modes to place).
_MODES_MARK = "\x00"
_MODES_MARK_TEXT = '"\\u0000"'


#: A string as ``json.dumps`` writes it (ASCII, escaped).
_string = json.encoder.encode_basestring_ascii


def _fast_document(head: dict[str, Any], items: list[dict[str, Any]], modes_of: list[list[Any]],
                   explanations: list[str | None]) -> str | None:
    """:func:`predictions_document`'s text with the modes' numbers formatted at once and the rest written by one
    ``json`` call (None: some mode is not a :class:`~cpt_predictor.formats.modes.Mode` of numbers in mm, for ``json``
    to write or reject).  ``items`` get their ``modes`` (a placeholder) and ``explanation``."""
    from cpt_predictor.formats.modes import Mode

    modes = [m for ms in modes_of for m in ms]
    if not all(type(m) is Mode for m in modes):
        return None
    numbers = _number_texts([a for m in modes for a in (m.x, m.y, m.s)])
    if numbers is None:
        return None
    mode_texts = []
    for j, m in enumerate(modes):
        x, y, s = numbers[3 * j:3 * j + 3]
        p, dt = _number_or_null(m.probability), float(m.dt)
        if not math.isfinite(dt):
            return None  # (json rejects it)
        mode_texts.append(f'{{"decision":{_string(str(m.decision))},"probability":{"null" if p is None else repr(p)},'
                          f'"dt":{dt!r},"x":[{x}],"y":[{y}],"s":[{s}]}}')
    marked = []  # per pair with modes: the text of its modes
    j = 0
    for item, ms, expl in zip(items, modes_of, explanations, strict=True):
        if ms:
            item["modes"] = _MODES_MARK
            marked.append("[" + ",".join(mode_texts[j:j + len(ms)]) + "]")
            j += len(ms)
        if expl is not None:
            item["explanation"] = expl
    parts = _dumps({**head, "pairs": items}).split(_MODES_MARK_TEXT)
    if len(parts) != len(marked) + 1:
        return None  # (a string of the document's own is the mark: json writes it all)
    return "".join(itertools.chain.from_iterable(zip(parts, [*marked, ""], strict=True)))


#: Integer digits :func:`_number_texts` writes at most (|value| < 10 000 km).
_INT_DIGITS = 7
_POWERS = 10 ** np.arange(_INT_DIGITS, dtype=np.int64)


def _number_texts(arrays: Sequence[Sequence[float]]) -> list[str] | None:
    """Per array, its numbers as ``json.dumps`` writes them (``repr``), comma-separated, computed for all at once;
    None unless every number is finite, below 10^7 in magnitude and the double nearest a multiple of 0.001.

    Such a double's shortest round-trip text (``repr``) is that multiple's decimal with trailing zeros dropped,
    one kept after the point (``12.0``, ``-0.5``, ``-0.0``): built here as bytes by numpy, digit by digit.
    """
    lengths = [len(a) for a in arrays]
    n = sum(lengths)
    if n == 0:
        return ["" for _ in arrays]
    if all(type(a) is np.ndarray for a in arrays):  # a Mode's arrays: joined, not read number by number
        flat = np.concatenate(arrays).astype(float, copy=False)
    else:
        flat = np.fromiter(itertools.chain.from_iterable(arrays), dtype=float, count=n)
    with np.errstate(invalid="ignore"):
        k = np.rint(flat * 1000.0)
        if not (np.abs(flat) < 10.0 ** _INT_DIGITS).all() or not (k / 1000.0 == flat).all():
            return None
    mm = np.abs(k).astype(np.int64)
    whole, frac = np.divmod(mm, 1000)
    digits = len(str(int(whole.max())))  # integer digits of the widest number
    width = digits + 6  # sign, the integer digits, point, 3 decimals, comma
    chars = np.empty((n, width), dtype=np.uint8)
    keep = np.ones((n, width), dtype=bool)
    chars[:, 0] = ord("-")
    keep[:, 0] = np.signbit(flat)
    for j in range(digits):  # column digits - j: the digit of 10**j, kept from the first non-zero one
        chars[:, digits - j] = 48 + (whole // 10 ** j) % 10
        if j:
            keep[:, digits - j] = whole >= 10 ** j
    p = digits + 1
    chars[:, p] = ord(".")
    chars[:, p + 1] = 48 + frac // 100
    chars[:, p + 2] = 48 + (frac // 10) % 10
    chars[:, p + 3] = 48 + frac % 10
    keep[:, p + 2] = frac % 100 != 0
    keep[:, p + 3] = frac % 10 != 0
    chars[:, p + 4] = ord(",")
    text = chars[keep].tobytes().decode("ascii")
    # the characters of each number (its comma included), summed per array: where each array's text ends
    size = (4 + keep[:, 0] + keep[:, p + 2] + keep[:, p + 3]).astype(np.int64)
    size += np.searchsorted(_POWERS[1:digits], whole, side="right")  # integer digits after the first
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    ends = np.concatenate([[0], np.cumsum(size)])[bounds].tolist()
    out = [text[ends[i]:ends[i + 1] - 1] if lengths[i] else "" for i in range(len(lengths))]
    return out


def _mode_item(mode: Any) -> dict[str, Any]:
    """A mode (:class:`~cpt_predictor.formats.modes.Mode` or its dict) as the document writes it."""
    m = mode.document() if hasattr(mode, "document") else dict(mode)
    return {"decision": str(m["decision"]), "probability": _number_or_null(m["probability"]),
            "dt": float(m["dt"]), **{k: [float(v) for v in m[k]] for k in ("x", "y", "s")}}


def _mode_problem(mode: Any) -> str | None:
    """What is wrong with a document's mode, or None."""
    if not isinstance(mode, dict):
        return f"must be an object, got {type(mode).__name__}"
    if mode.get("decision") not in ("pass", "yield"):
        return f"decision must be 'pass' or 'yield', got {mode.get('decision')!r}"
    if not (mode.get("probability") is None or _is_number(mode.get("probability"))) or not _is_number(mode.get("dt")):
        return "probability and dt must be numbers"
    arrays = [mode.get(k) for k in ("x", "y", "s")]
    if not all(isinstance(a, list) and all(_is_number(v) for v in a) for a in arrays):
        return "x, y and s must be lists of numbers"
    if len({len(a) for a in arrays}) != 1:
        return "x, y and s must have one value per step"
    return None


def _id_value(oid: Any) -> int | str:
    """An object id as the document writes it: an integer for a canonical decimal (ASCII digits, no
    leading zero, at most 18 digits), else the string (so the string's text survives the round trip)."""
    if _is_int(oid):
        return int(oid)
    text = str(oid)
    if text.isascii() and text.isdigit() and len(text) <= 18 and text == str(int(text)):
        return int(text)  # canonical decimal only: a UUID's hex "000...03" stays the string it is
    return text


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) and math.isfinite(v)


def parse_predictions_document(text: str | bytes) -> dict[str, Any]:
    """The document in ``text``, checked against the schema; PredictionDocumentError says what is wrong."""
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PredictionDocumentError(f"not JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise PredictionDocumentError(f"expected a JSON object, got {type(doc).__name__}")
    if doc.get("schema") != SCHEMA:
        raise PredictionDocumentError(f"schema must be {SCHEMA!r}, got {doc.get('schema')!r}")
    if doc.get("version") not in READABLE_VERSIONS:
        raise PredictionDocumentError(f"unsupported version {doc.get('version')!r} (this reader knows "
                                      f"{', '.join(map(str, READABLE_VERSIONS))})")
    if not _is_number(doc.get("stamp")):
        raise PredictionDocumentError(f"stamp must be a finite number, got {doc.get('stamp')!r}")
    if not isinstance(doc.get("frame_id"), str):
        raise PredictionDocumentError(f"frame_id must be a string, got {doc.get('frame_id')!r}")
    pairs = doc.get("pairs")
    if not isinstance(pairs, list):
        raise PredictionDocumentError(f"pairs must be a list, got {type(pairs).__name__}")
    for i, pair in enumerate(pairs):
        if not isinstance(pair, dict):
            raise PredictionDocumentError(f"pairs[{i}] must be an object, got {type(pair).__name__}")
        missing = [k for k in PAIR_FIELDS if k not in pair]
        if missing:
            raise PredictionDocumentError(f"pairs[{i}]: missing {', '.join(missing)}")
        zone = pair["zone_id"]
        if not (isinstance(zone, str) or _is_int(zone)):
            raise PredictionDocumentError(f"pairs[{i}].zone_id must be a string or integer, got {zone!r}")
        for k in ID_FIELDS:
            if not (_is_int(pair[k]) or isinstance(pair[k], str)):
                raise PredictionDocumentError(f"pairs[{i}].{k} must be an integer or a string, got {pair[k]!r}")
        if not _is_int(pair["timestamp_ms"]):
            raise PredictionDocumentError(f"pairs[{i}].timestamp_ms must be an integer, got {pair['timestamp_ms']!r}")
        for k in FLOAT_FIELDS:
            if pair[k] is not None and not _is_number(pair[k]):
                raise PredictionDocumentError(f"pairs[{i}].{k} must be a number or null, got {pair[k]!r}")
        if pair["decision"] not in DECISIONS:
            raise PredictionDocumentError(f"pairs[{i}].decision must be one of {DECISIONS}, got {pair['decision']!r}")
        for k in EGO_FIELDS:
            if k in pair and pair[k] is not None and not _is_number(pair[k]):
                raise PredictionDocumentError(f"pairs[{i}].{k} must be a number or null, got {pair[k]!r}")
        if "explanation" in pair and not isinstance(pair["explanation"], str):
            raise PredictionDocumentError(f"pairs[{i}].explanation must be a string, got {pair['explanation']!r}")
        modes = pair.get("modes", [])
        if not isinstance(modes, list):
            raise PredictionDocumentError(f"pairs[{i}].modes must be a list, got {type(modes).__name__}")
        for j, mode in enumerate(modes):
            problem = _mode_problem(mode)
            if problem:
                raise PredictionDocumentError(f"pairs[{i}].modes[{j}]: {problem}")
    return doc


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


#: Columns of :func:`predictions_table`: header, width, and how to render a pair's value.
_COLUMNS = (
    ("zone", 12, lambda p: str(p["zone_id"])[:12]),
    ("target", 6, lambda p: str(p["target_id"])),
    ("inter", 6, lambda p: str(p["interacting_id"])),
    ("t_ms", 8, lambda p: str(p["timestamp_ms"])),
    ("P(pass)", 7, lambda p: _fmt(p["p_pass"], ".3f")),
    ("decision", 8, lambda p: decision_label(p["decision"])),
    ("p_Iy", 5, lambda p: _fmt(p["p_interacting_yields"], ".2f")),
    ("TTC_T", 6, lambda p: _fmt(p["ttc_target"], ".2f")),
    ("TTC_I", 6, lambda p: _fmt(p["ttc_interacting"], ".2f")),
    ("s_T", 7, lambda p: _fmt(p["s_target"], ".1f")),
    ("s_I", 7, lambda p: _fmt(p["s_interacting"], ".1f")),
    ("V_pass", 7, lambda p: _fmt(p["v_pass"], ".3g")),
    ("V_yield", 7, lambda p: _fmt(p["v_yield"], ".3g")),
)


def predictions_table(doc: Mapping[str, Any], explain: bool = False) -> list[str]:
    """Readable lines of a parsed document: a title line, a header, one row per pair (by zone, target).

    ``explain``: under each row its ``explanation`` (the document's, else made from the row's values).
    """
    pairs = sorted(doc["pairs"], key=lambda p: (str(p["zone_id"]), str(p["target_id"]), str(p["interacting_id"])))
    n = len(pairs)
    lines = [f"stamp {doc['stamp']:.3f} s  frame {doc['frame_id']}  {n} pair{'s' if n != 1 else ''}"]
    if pairs:
        lines.append("  ".join(h.rjust(w) for h, w, _ in _COLUMNS))
        for p in pairs:
            lines.append("  ".join(f(p).rjust(w) for _, w, f in _COLUMNS))
            if explain:
                lines.append(f"    {p['target_id']} vs {p['interacting_id']}: {p.get('explanation') or explanation(p)}")
    return lines


def _num(v: Any) -> float:
    return float(v) if v is not None else math.nan


def explanation(row: Mapping[str, Any]) -> str:
    """One line on why a pair's prediction is what it is: the two prospects, p_Iy, and what decided.

    The prospect values V(pass), V(yield) (eq. CPT) give P(pass) (eqs. soft-max-1/2) with the belief
    p_Iy that I yields (eq. probability_approximation).  What decided is read from P(pass) with that
    belief fixed to 1 and to 0 (``p_pass_if_ego_yields`` / ``p_pass_if_ego_continues``, which the
    model computes for every pair: :func:`~cpt_predictor.model.decision.conditional_p_pass`): if both
    are on the same side of 1/2, the outcomes decided (T passes, or yields, whatever I does); if not,
    the belief p_Iy did.  A row without them (a document's pair) names the values only; a pair whose
    target is the ego with its decision not predicted says so.
    """
    p = _num(row.get("p_pass"))
    p_iy = _num(row.get("p_interacting_yields"))
    if not math.isfinite(p):
        return f"the target's own decision is not predicted (p_Iy {p_iy:.2f})"
    v_pass, v_yield = _num(row.get("v_pass")), _num(row.get("v_yield"))
    rel = ">" if v_pass > v_yield else "<" if v_pass < v_yield else "="
    text = (f"{decision_label(decision_of(p))} {p:.2f}: V(pass) {v_pass:.2f} {rel} V(yield) {v_yield:.2f}, "
            f"p_Iy {p_iy:.2f}")
    if_yields, if_not = _num(row.get("p_pass_if_ego_yields")), _num(row.get("p_pass_if_ego_continues"))
    if not (math.isfinite(if_yields) and math.isfinite(if_not)):
        return text
    given = f"P(pass) {if_yields:.2f} if I yields, {if_not:.2f} if not"
    if if_yields >= 0.5 and if_not >= 0.5:
        return f"{text}; it passes whatever I does ({given}): the outcomes decided"
    if if_yields < 0.5 and if_not < 0.5:
        return f"{text}; it yields whatever I does ({given}): the outcomes decided"
    return f"{text}; it passes only if I yields ({given}): the belief p_Iy decided"
