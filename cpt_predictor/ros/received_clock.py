"""The newest ``/clock`` the middleware received for a node: :class:`ReceivedClock`.

With ``use_sim_time`` a node's clock moves only when its executor runs rclpy's time source callback.
A callback that drains a backlog of input messages runs while the ``/clock`` messages wait, so a node
behind its input (a loaded machine) compared the stamps of queued messages with a clock that lagged
by its own lag: a replay at 4x stamps a second of bag time in 250 ms of wall time, and real
observations came out "more than ``max_stamp_ahead_ms`` ahead of the clock" and were lost (whole
frames of a replay went missing).  The clock a queued message must be checked against is the one at
its arrival, and the newest ``/clock`` received so far is at least that: this class reads it, from a
depth-1 subscription of its own (as rclpy's time source's), taken at each look.
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

CLOCK_TOPIC = "/clock"
#: A reading is reused for this long (wall time): a look costs ~5-10 us (a clock query and a take), a drain of
#: thousands of messages looks once a message, and a millisecond is nothing next to ``max_stamp_ahead_ms``.
REUSE_NS = 1_000_000


class ReceivedClock:
    """The newest ``/clock`` a node's middleware holds, read without waiting for the executor."""

    def __init__(self, node: Any) -> None:
        self._node = node
        self._sub: Any = None
        self._ns: int | None = None
        self._read_at_ns = -REUSE_NS
        self._reading = 0
        self._subscribe_if_sim_time()

    def _subscribe_if_sim_time(self) -> bool:
        """Subscribe (once) if the node is on sim time (at start, or switched on later); whether it is."""
        if not getattr(self._node.get_clock(), "ros_time_is_active", False):
            return False
        if self._sub is None:  # as rclpy's time source subscribes
            self._sub = self._node.create_subscription(
                Clock, CLOCK_TOPIC, self._on_clock, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        return True

    def _on_clock(self, msg: Clock) -> None:
        self._ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def now_ns(self) -> int:
        """The node's clock now, or with sim time active the newest ``/clock`` received (ns).

        The newest, not the largest: a looped bag's clock jumping back must show as such.  Before this
        subscription's first message: the node's clock.  A reading younger than :data:`REUSE_NS` is reused.
        """
        mono = time.monotonic_ns()
        if mono - self._read_at_ns < REUSE_NS:
            return self._reading
        self._read_at_ns, self._reading = mono, self._read()
        return self._reading

    def _read(self) -> int:
        clock = self._node.get_clock()
        if not self._subscribe_if_sim_time():
            return clock.now().nanoseconds
        with self._sub.handle:
            taken = self._sub.handle.take_message(Clock, False)
        if taken is not None:
            self._on_clock(taken[0])
        return clock.now().nanoseconds if self._ns is None else self._ns
