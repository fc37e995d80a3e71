"""The typed output: ``cpt_predictor_msgs/msg/PairPredictionArray`` on ``~/pair_predictions``.

Every field of a pair of the JSON document (ids as strings), the two conditional probabilities
(NaN unless the interacting vehicle is the ego) and the predicted modes
(:mod:`cpt_predictor.formats.modes`).  The message
classes come from the interface package the bootstrap builds (``msgs/cpt_predictor_msgs``); a node
whose environment lacks it warns once and publishes the JSON document only.
"""

from __future__ import annotations

import math
from typing import Any

from cpt_predictor.formats.pair_predictions_cdr import encode_pair_predictions

#: The node-relative topic of the typed output.
TOPIC = "~/output/pairs"
_FLOATS = ("p_pass", "p_yield", "v_pass", "v_yield", "p_interacting_yields", "ttc_target", "ttc_interacting",
           "s_target", "s_interacting", "p_pass_if_ego_yields", "p_pass_if_ego_continues")


class TypedPredictions:
    """A publisher of PairPredictionArray, or a no-op when the interface package is missing."""

    def __init__(self, publisher: Any, array_cls: Any, pair_cls: Any, mode_cls: Any = None) -> None:
        """Use :meth:`create`."""
        self.publisher, self._array, self._pair, self._mode = publisher, array_cls, pair_cls, mode_cls

    @classmethod
    def create(cls, node: Any) -> TypedPredictions:
        """The typed output of ``node`` (a warning and a no-op publisher without cpt_predictor_msgs)."""
        try:
            from cpt_predictor_msgs.msg import PairPrediction, PairPredictionArray, PredictedMode
        except ImportError as exc:
            node.get_logger().warning(
                f"cpt_predictor_msgs is not importable ({exc}): publishing the JSON document only; build the "
                "interface packages (scripts/bootstrap.sh) and source scripts/ros_env.sh for the typed output")
            return cls(None, None, None)
        return cls(node.create_publisher(PairPredictionArray, TOPIC, 100), PairPredictionArray, PairPrediction,
                   PredictedMode)

    def message(self, stamp_ms: int, rows: list[dict[str, Any]], frame_id: str) -> Any:
        """The PairPredictionArray of one frame's prediction rows."""
        arr = self._array()
        arr.header.frame_id = frame_id
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(int(stamp_ms), 1000)
        arr.header.stamp.nanosec *= 1_000_000
        for row in rows:
            p = self._pair(zone_id=str(row["zone_id"]), target_id=str(row["target_id"]),
                           interacting_id=str(row["interacting_id"]), timestamp_ms=int(row["timestamp_ms"]),
                           decision=str(row["decision"]))
            for name in _FLOATS:
                setattr(p, name, float(row.get(name, math.nan)))
            p.modes = [self._mode(decision=m.decision, probability=m.probability, dt=m.dt, x=m.x.tolist(),
                                  y=m.y.tolist(), s=m.s.tolist()) for m in row.get("modes", [])]
            arr.pairs.append(p)
        return arr

    def publish(self, stamp_ms: int, rows: list[dict[str, Any]], frame_id: str) -> None:
        """Publish a frame's rows (nothing without the interface package): the bytes of :meth:`message`, written by
        :func:`~cpt_predictor.formats.pair_predictions_cdr.encode_pair_predictions` (~10x faster than the message)."""
        if self.publisher is not None and self.publisher.get_subscription_count() > 0:  # built for a listener only
            self.publisher.publish(encode_pair_predictions(stamp_ms, rows, frame_id))
