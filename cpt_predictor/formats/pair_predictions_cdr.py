"""``cpt_predictor_msgs/msg/PairPredictionArray`` as CDR bytes, straight from a frame's prediction rows (no ROS import).

Building the message as rclpy objects (a ``PairPrediction`` and two ``PredictedMode`` per pair, 30-step
arrays copied into each) and serializing it cost ~30 us per pair; written here with :mod:`struct`, the same
bytes (``test/test_pair_predictions_cdr.py`` checks them against rclpy's serializer) in a few.  The node
publishes them raw (``Publisher.publish`` takes bytes).

Layout (XCDR1 little endian: a 4-byte encapsulation header ``00 01 00 00``, then every primitive aligned
to its size relative to the end of that header): ``std_msgs/Header`` (``int32 sec, uint32 nanosec,
string frame_id``), ``PairPrediction[] pairs``, each: ``string zone_id, target_id, interacting_id``,
``int64 timestamp_ms``, 9 ``float64`` (:data:`FLOATS`), ``string decision``, 2 ``float64``
(:data:`EGO_FLOATS`), ``PredictedMode[] modes``, each: ``string decision``, ``float64 probability, dt``,
``float64[] x, y, s``.  A string: ``uint32`` length with its terminating NUL, UTF-8 bytes, NUL.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cpt_predictor.formats.predicted_objects_cdr import CDR_LE

#: The float64 fields after ``timestamp_ms``, in the message's order.
FLOATS = ("p_pass", "p_yield", "v_pass", "v_yield", "p_interacting_yields", "ttc_target", "ttc_interacting",
          "s_target", "s_interacting")
#: The float64 fields after ``decision`` (NaN unless the interacting vehicle is the ego).
EGO_FLOATS = ("p_pass_if_ego_yields", "p_pass_if_ego_continues")
_ZEROS = bytes(8)
_U32 = struct.Struct("<I")
_Q_9D = struct.Struct("<q9d")
_2D = struct.Struct("<2d")
_F8 = np.dtype("<f8")


def _string(buf: bytearray, text: str) -> None:
    """Append a CDR string (``buf`` is 4-aligned before its length)."""
    _align(buf, 4)
    data = text.encode("utf-8")
    buf += _U32.pack(len(data) + 1)
    buf += data
    buf += b"\x00"


def _align(buf: bytearray, size: int) -> None:
    """Pad ``buf`` so that the next primitive of ``size`` bytes is aligned (offsets count from after the
    4-byte encapsulation header)."""
    buf += _ZEROS[:-(len(buf) - 4) % size]


def _doubles(buf: bytearray, values: np.ndarray | Sequence[float]) -> None:
    """Append a ``float64[]``: its length (4-aligned), then the values (8-aligned; an empty one is not aligned).
    A float64 array (a :class:`~cpt_predictor.formats.modes.Mode`'s) is copied as its bytes."""
    _align(buf, 4)
    n = len(values)
    buf += _U32.pack(n)
    if n:
        _align(buf, 8)
        if type(values) is np.ndarray and values.dtype == _F8:
            buf += values.tobytes()
        else:
            buf += struct.pack(f"<{n}d", *values)


def encode_pair_predictions(stamp_ms: int, rows: Sequence[Mapping[str, Any]], frame_id: str) -> bytes:
    """The CDR bytes of the PairPredictionArray of one frame's rows (what ``TypedPredictions.message`` holds)."""
    buf = bytearray(CDR_LE)
    sec, ms = divmod(int(stamp_ms), 1000)
    frame = str(frame_id).encode("utf-8")
    buf += struct.pack("<iII", sec, ms * 1_000_000, len(frame) + 1)
    buf += frame
    buf += b"\x00"
    _align(buf, 4)
    buf += _U32.pack(len(rows))
    nan = math.nan
    for row in rows:
        _string(buf, str(row["zone_id"]))
        _string(buf, str(row["target_id"]))
        _string(buf, str(row["interacting_id"]))
        _align(buf, 8)
        buf += _Q_9D.pack(int(row["timestamp_ms"]), *(float(row.get(k, nan)) for k in FLOATS))
        _string(buf, str(row["decision"]))
        _align(buf, 8)
        buf += _2D.pack(*(float(row.get(k, nan)) for k in EGO_FLOATS))
        modes = row.get("modes") or ()
        _align(buf, 4)
        buf += _U32.pack(len(modes))
        for m in modes:
            _string(buf, str(m.decision))
            _align(buf, 8)
            buf += _2D.pack(float(m.probability), float(m.dt))
            x, y, s = m.x, m.y, m.s
            n = len(x)
            if n and type(x) is type(y) is type(s) is np.ndarray and len(y) == len(s) == n and (
                    x.dtype == y.dtype == s.dtype == _F8):
                # (8-aligned here and after each array: each is its length, 4 bytes of padding, its values)
                head = _U32.pack(n) + _ZEROS[:4]
                buf += head
                buf += x.tobytes()
                buf += head
                buf += y.tobytes()
                buf += head
                buf += s.tobytes()
            else:
                _doubles(buf, x)
                _doubles(buf, y)
                _doubles(buf, s)
    return bytes(buf)
