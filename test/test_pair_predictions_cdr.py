"""The typed output's bytes: ``encode_pair_predictions`` writes what rclpy serializes of ``TypedPredictions.message``
(the same message when read back by rclpy; the bytes differ in the padding only, which rclpy does not zero, and
rclpy's buffer may end in spare bytes after the message)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpt_predictor.formats.modes import Mode
from cpt_predictor.formats.pair_predictions_cdr import EGO_FLOATS, FLOATS, encode_pair_predictions

msgs = pytest.importorskip("cpt_predictor_msgs.msg", reason="the interface packages are not built (bootstrap)")
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from cpt_predictor.ros.typed_predictions import TypedPredictions  # noqa: E402

TYPED = TypedPredictions(None, msgs.PairPredictionArray, msgs.PairPrediction, msgs.PredictedMode)


def _same_message(stamp_ms: int, rows: list[dict], frame_id: str) -> None:
    raw = encode_pair_predictions(stamp_ms, rows, frame_id)
    msg = TYPED.message(stamp_ms, rows, frame_id)
    assert len(raw) <= len(serialize_message(msg))
    got = deserialize_message(raw, msgs.PairPredictionArray)
    # NaN != NaN: compare the messages with every NaN made a number both sides
    for m in (got, msg):
        for p in m.pairs:
            for k in (*FLOATS, *EGO_FLOATS):
                if math.isnan(getattr(p, k)):
                    setattr(p, k, -12345.0)
    assert got == msg


def _ros_text(max_size: int) -> st.SearchStrategy[str]:
    """Text as ROS strings hold it: UTF-8 without NUL (the terminator)."""
    return st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=max_size)


def _row(i: int, rng: np.random.Generator, ids: tuple[str, str, str], n_steps: int, ego: bool) -> dict:
    row = {"zone_id": ids[0], "target_id": ids[1], "interacting_id": ids[2], "timestamp_ms": 10_000 + i,
           **{k: float(v) for k, v in zip(FLOATS, rng.normal(size=len(FLOATS)), strict=True)},
           "decision": ("pass", "yield", "none")[i % 3]}
    row["ttc_interacting"] = math.inf if i % 2 else math.nan
    if ego:
        row.update({k: float(rng.uniform()) for k in EGO_FLOATS})
    if n_steps >= 0:
        xs = [tuple(rng.uniform(-100, 100, n_steps).tolist()) for _ in range(3)]
        row["modes"] = [Mode("pass", 0.7, 0.5, *xs, (0.0,) * n_steps),
                        Mode("yield", 0.3, 0.5, xs[2], xs[0], xs[1], (0.0,) * n_steps)]
    return row


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(_ros_text(max_size=7), _ros_text(max_size=5), _ros_text(max_size=33), st.integers(-1, 31),
                          st.booleans()), max_size=6),
       st.integers(0, 2**31 - 1), _ros_text(max_size=6), st.integers(0, 10_000))
def test_the_bytes_are_rclpys(pairs, stamp_ms, frame_id, seed):
    """Every field and alignment (odd string lengths, UTF-8, modes of 0..31 steps or none, the ego's fields)."""
    rng = np.random.default_rng(seed)
    rows = [_row(i, rng, (z, t, o), n, ego) for i, (z, t, o, n, ego) in enumerate(pairs)]
    _same_message(stamp_ms, rows, frame_id)


def test_a_frame_of_the_node_gives_the_same_bytes():
    rng = np.random.default_rng(1)
    rows = [_row(i, rng, ("ft_entry_2", str(100 + i), "0" * 31 + str(i % 10)), 30, i == 4) for i in range(40)]
    _same_message(1_234_567, rows, "map")
    _same_message(5, [], "map")
    # and the test can fail: another value anywhere is another message
    rows[3]["modes"][1] = Mode("yield", 0.3, 0.5, (1.0,), (2.0,), (3.0,), (0.0,))
    raw = encode_pair_predictions(1_234_567, rows, "map")
    rows[3]["modes"][1] = Mode("yield", 0.3, 0.5, (1.0,), (2.0,), (3.5,), (0.0,))
    assert deserialize_message(raw, msgs.PairPredictionArray) != TYPED.message(1_234_567, rows, "map")
