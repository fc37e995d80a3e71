"""The processing-time diagnostics of Autoware's predictor, for ``cpt_predictor_node`` (no ROS import).

Autoware's ``map_based_prediction`` reports per frame ``processing_time_ms`` and
``is_processing_in_time`` (the time within ``processing_time_tolerance_ms``: else WARN), and
``consecutive_excess_duration_ms`` / ``is_consecutive_excess_duration_ok`` (how long, in stamps, the
frames have been over the tolerance without a break: ERROR from
``processing_time_consecutive_excess_tolerance_ms`` on).  :class:`ProcessingTime` keeps the same
keys and rule for the node's periodic ``/diagnostics`` status (the last frame's values); the node
also publishes each frame's time on ``~/debug/processing_time_ms``.
"""

from __future__ import annotations

#: DiagnosticStatus levels.
OK, WARN, ERROR = 0, 1, 2


class ProcessingTime:
    """The last frame's processing time against the tolerances (module docstring)."""

    def __init__(self, tolerance_ms: float, consecutive_excess_tolerance_ms: float) -> None:
        """Tolerances as the node's parameters of the same names."""
        self.tolerance_ms = tolerance_ms
        self.consecutive_excess_tolerance_ms = consecutive_excess_tolerance_ms
        self.processing_time_ms = 0.0
        self._last_in_time_ms: int | None = None
        self._stamp_ms: int | None = None

    def add(self, stamp_ms: int, processing_time_ms: float) -> None:
        """One processed frame: its stamp (ms) and processing time (ms)."""
        self.processing_time_ms = float(processing_time_ms)
        self._stamp_ms = int(stamp_ms)
        if self.in_time or self._last_in_time_ms is None or stamp_ms < self._last_in_time_ms:
            self._last_in_time_ms = int(stamp_ms)  # (a stamp before it: time went back, start over)

    @property
    def in_time(self) -> bool:
        """``is_processing_in_time``: the last frame within the tolerance."""
        return self.processing_time_ms <= self.tolerance_ms

    @property
    def consecutive_excess_ms(self) -> float:
        """``consecutive_excess_duration_ms``: stamps since the last frame that was in time."""
        if self._stamp_ms is None or self._last_in_time_ms is None:
            return 0.0
        return float(self._stamp_ms - self._last_in_time_ms)

    @property
    def level(self) -> int:
        """ERROR once over the tolerance for ``consecutive_excess_tolerance_ms``, WARN while over it, else OK."""
        if self.consecutive_excess_ms >= self.consecutive_excess_tolerance_ms > 0.0:
            return ERROR
        return OK if self.in_time else WARN

    def message(self) -> str:
        """What is wrong, in Autoware's words (empty when OK)."""
        if self.level == ERROR:
            return (f"Processing time exceeded consecutively in a long term: {self.consecutive_excess_tolerance_ms:g}"
                    f"[ms] < {self.consecutive_excess_ms:g}[ms]")
        if self.level == WARN:
            return f"Processing time exceeded: {self.tolerance_ms:g}[ms] < {self.processing_time_ms:.3g}[ms]"
        return ""

    def values(self) -> dict[str, object]:
        """The diagnostics' key-values (Autoware's keys; booleans as ``true`` / ``false``)."""
        return {
            "processing_time_ms": self.processing_time_ms,
            "is_processing_in_time": "true" if self.in_time else "false",
            "consecutive_excess_duration_ms": self.consecutive_excess_ms,
            "is_consecutive_excess_duration_ok": "true" if self.consecutive_excess_ms
            < self.consecutive_excess_tolerance_ms else "false",
        }
