"""Subscribe to the predictions topic and show each document (``cpt-predictor echo``).

Documents are checked with :func:`cpt_predictor.formats.prediction_document.parse_predictions_document`;
a malformed one is counted and reported by a throttled warning (rclpy logger,
``throttle_duration_sec``), never fatal.  Output per valid document: the raw JSON on one line
(``json_lines``), or the table of :func:`~cpt_predictor.formats.prediction_document.predictions_table`,
redrawn in place on a terminal and printed as plain blocks of lines otherwise.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from typing import TextIO

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from cpt_predictor.formats.prediction_document import (
    PredictionDocumentError,
    parse_predictions_document,
    predictions_table,
)

CLEAR_SCREEN = "\x1b[H\x1b[2J"
WARN_PERIOD_S = 2.0


@dataclass
class EchoSummary:
    """What an echo run saw."""

    documents: int = 0
    malformed: int = 0
    seconds: float = 0.0
    count_reached: bool = False


class PredictionsEcho:
    """Prints the documents arriving on ``topic`` through ``node`` (see the module docstring)."""

    def __init__(
        self,
        node: Node,
        topic: str,
        *,
        json_lines: bool = False,
        explain: bool = False,
        reliable: bool = True,
        out: TextIO | None = None,
    ) -> None:
        self.node = node
        self.json_lines = json_lines
        self.explain = explain
        self.out = out or sys.stdout
        self.refresh = (not json_lines) and self.out.isatty()
        self.summary = EchoSummary()
        qos = QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
        )
        self.subscription = node.create_subscription(String, topic, self._on_message, qos)

    def _on_message(self, msg: String) -> None:
        text = msg.data
        try:
            doc = parse_predictions_document(text)
        except PredictionDocumentError as exc:
            self.summary.malformed += 1
            self.node.get_logger().warn(
                f"malformed predictions document ({self.summary.malformed} so far): {exc}; "
                f"starts {text[:60]!r}",
                throttle_duration_sec=WARN_PERIOD_S,
            )
            return
        self.summary.documents += 1
        if self.json_lines:
            line = text if ("\n" not in text and "\r" not in text) else json.dumps(doc, separators=(",", ":"))
            self.out.write(line + "\n")
        else:
            lines = predictions_table(doc, explain=self.explain)
            if self.refresh:
                self.out.write(CLEAR_SCREEN)
            self.out.write("\n".join(lines) + "\n" + ("" if self.refresh else "\n"))
        self.out.flush()

    def run(self, count: int | None = None, timeout_s: float | None = None) -> EchoSummary:
        """Spin until ``count`` valid documents arrived or ``timeout_s`` passed (both optional)."""
        executor = SingleThreadedExecutor(context=self.node.context)
        executor.add_node(self.node)
        start = time.monotonic()
        try:
            while count is None or self.summary.documents < count:
                left = None if timeout_s is None else timeout_s - (time.monotonic() - start)
                if left is not None and left <= 0:
                    break
                executor.spin_once(timeout_sec=0.1 if left is None else min(0.1, left))
        finally:
            self.summary.seconds = time.monotonic() - start
            self.summary.count_reached = count is not None and self.summary.documents >= count
            executor.remove_node(self.node)
            executor.shutdown()
        return self.summary
