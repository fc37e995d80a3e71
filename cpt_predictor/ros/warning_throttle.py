"""The node's throttled warnings: at most one per reason every few seconds (no ROS import).

Not rclpy's ``throttle_duration_sec``: its logger finds its call site with ``inspect`` on every call,
logged or not, ~2 ms each on this machine, and a flood of bad input (~900 rejections/s in
``test_node_equivalence``'s hostile neighbour) would starve the node.  :meth:`WarningThrottle.due`
costs ~0.2 us.
"""

from __future__ import annotations

import math
import time


class WarningThrottle:
    """Whether a warning of a reason is due: its first, then at most one every ``period_s`` (monotonic clock)."""

    def __init__(self, period_s: float) -> None:
        """Seconds between two warnings of the same reason."""
        self.period_s = period_s
        #: When (monotonic s) each reason was last warned about.
        self._warned: dict[str, float] = {}

    def due(self, reason: str) -> bool:
        """True (and the reason's period restarts) if a warning of ``reason`` may be logged now."""
        now = time.monotonic()
        if now - self._warned.get(reason, -math.inf) < self.period_s:
            return False
        self._warned[reason] = now
        return True
