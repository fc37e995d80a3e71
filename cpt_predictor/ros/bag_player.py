"""Play a rosbag2 into the ROS graph at recorded timing, publishing ``/clock`` (no ``ros2 bag`` here).

Timing: playback starts at bag time ``origin = bag start + start_s``; a message recorded at bag
time ``t`` is published at wall time ``wall0 + (t - origin) / rate`` (a monotonic clock; the
player sleeps until then, and publishes immediately when it is behind).  The bytes stored in the
bag are published as they are (rclpy raw publishing), on one publisher per topic of the type the
bag's connection names.

``/clock`` (``rosgraph_msgs/Clock``) carries the bag time: ``origin + (wall - wall0) * rate``, at
``clock_hz`` (wall) and in addition exactly the message's time just before the first message of a
new time step, so a ``use_sim_time`` node never sees a message stamped ahead of its clock.  Within
one pass the clock never goes backwards; with ``loop`` every new pass starts again at ``origin``
(time jumps backwards; consumers must clear their history).

Topic names are the bag's, or what ROS remapping rules (``remap`` of the command, i.e.
``--ros-args -r FROM:=TO``) make of them; that includes ``/clock``.

QoS: publishers are reliable, volatile, keep-last (depth = the bag's offered depth, at least
100), which matches both reliable and best-effort (sensor-data) subscribers.  ``/clock`` is
reliable keep-last 1, which rclpy's best-effort ``/clock`` subscription accepts.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from cpt_predictor.ros.message_types import message_class

CLOCK_TOPIC = "/clock"
MIN_DEPTH = 100
#: Pause after every topic has a subscriber, before the first message (discovery is two-sided).
SETTLE_S = 0.25


@dataclass
class PlaySummary:
    """What a :func:`play_bag` run did; ``lateness_s`` holds publish time minus schedule per message."""

    messages: int = 0
    clock_messages: int = 0
    passes: int = 0
    topics: int = 0
    skipped_topics: list[str] = field(default_factory=list)
    bag_seconds: float = 0.0
    wall_seconds: float = 0.0
    lateness_s: list[float] = field(default_factory=list)

    @property
    def achieved_rate(self) -> float:
        """Recorded seconds played per wall second (0 if nothing was played)."""
        return self.bag_seconds / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def text(self, rate: float) -> str:
        """A one-paragraph human summary."""
        late = np.asarray(self.lateness_s) * 1e3
        lat = f"lateness p50 {np.median(late):.1f} ms, max {late.max():.1f} ms" if late.size else "no messages"
        skipped = ""
        if self.skipped_topics:
            skipped = f"; skipped topics (type not installed): {', '.join(self.skipped_topics)}"
        return (
            f"replayed {self.messages} messages on {self.topics} topic(s) in {self.passes} pass(es): "
            f"{self.bag_seconds:.2f} s of recording in {self.wall_seconds:.2f} s wall, "
            f"achieved rate {self.achieved_rate:.2f}x (requested {rate:g}x); {lat}; "
            f"{self.clock_messages} /clock messages{skipped}"
        )


def _qos(depth: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(MIN_DEPTH, depth),
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def _offered_depth(connection) -> int:  # rosbags Connection
    profiles = getattr(connection.ext, "offered_qos_profiles", None) or []
    return max((int(p.depth) for p in profiles), default=0)


def _clock_message(t_ns: int) -> Clock:
    msg = Clock()
    msg.clock.sec = t_ns // 1_000_000_000
    msg.clock.nanosec = t_ns % 1_000_000_000
    return msg


def wait_for_subscribers(
    node: Node, publishers: list, timeout_s: float, log: Callable[[str], None], optional: list = ()
) -> bool:
    """Wait (at most ``timeout_s``) until every publisher has a matched subscription; True if all did.

    ``optional`` publishers (``/clock``) need no subscriber, but one the graph already shows must
    have matched, so its first messages are not lost either.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        missing = [p.topic_name for p in publishers if p.get_subscription_count() == 0]
        lagging = [p.topic_name for p in optional if p.get_subscription_count() < node.count_subscribers(p.topic_name)]
        if not missing and not lagging:
            # the writer side matched; give the readers a moment to match the writers too, or the
            # first messages only arrive with a later heartbeat
            time.sleep(SETTLE_S)
            return True
        if time.monotonic() >= deadline:
            missing += lagging
            shown = ", ".join(missing[:5]) + (" ..." if len(missing) > 5 else "")
            log(f"no subscriber after {timeout_s:g} s on {len(missing)} topic(s) ({shown}); playing anyway")
            return False
        time.sleep(0.02)


def play_bag(
    node: Node,
    bag: str | Path,
    *,
    rate: float = 1.0,
    start_s: float = 0.0,
    loop: bool = False,
    publish_clock: bool = True,
    clock_hz: float = 100.0,
    wait_subscribers_s: float = 0.0,
    summary: PlaySummary | None = None,
    log: Callable[[str], None] = lambda s: print(s, file=sys.stderr),
) -> PlaySummary:
    """Play ``bag`` through publishers of ``node`` (see the module docstring); returns what it did.

    Runs until the bag ends, or with ``loop`` until interrupted (KeyboardInterrupt); pass a
    ``summary`` to read what an interrupted run did, it is updated as messages go out.
    ``wait_subscribers_s`` > 0 first waits (at most that long) for a subscriber on every topic.
    ValueError for a bad rate/start or a bag without playable topics; FileNotFoundError if ``bag``
    is not a rosbag2 directory.
    """
    summary = PlaySummary() if summary is None else summary
    if not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f"--rate must be a positive number, got {rate}")
    if not (start_s >= 0 and np.isfinite(start_s)):
        raise ValueError(f"--start must be >= 0 seconds, got {start_s}")
    if publish_clock and not clock_hz > 0:
        raise ValueError(f"clock rate must be > 0 Hz, got {clock_hz}")
    bag = Path(bag)
    if not (bag / "metadata.yaml").is_file():
        raise FileNotFoundError(f"{bag}: not a rosbag2 directory (no metadata.yaml)")
    with Reader(bag) as reader:
        clock_pub = None
        if publish_clock:  # first, so it has matched its subscribers by the time the data topics have
            clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=1))
        publishers = {}
        playable = []
        for conn in reader.connections:
            if conn.topic in publishers:
                playable.append(conn)
                continue
            try:
                cls = message_class(conn.msgtype)
            except LookupError as exc:
                log(f"{bag}: skipping topic {conn.topic}: {exc}")
                summary.skipped_topics.append(conn.topic)
                continue
            publishers[conn.topic] = node.create_publisher(cls, conn.topic, _qos(_offered_depth(conn)))
            playable.append(conn)
        summary.topics = len(publishers)
        if not playable:
            raise ValueError(f"{bag}: no playable topics")
        origin = reader.start_time + round(start_s * 1e9)
        if origin > reader.end_time:
            raise ValueError(
                f"--start {start_s:g} s is past the end of {bag} ({(reader.end_time - reader.start_time) / 1e9:.3f} s)"
            )
        if wait_subscribers_s > 0:
            clock_list = [clock_pub] if clock_pub else []
            wait_for_subscribers(node, list(publishers.values()), wait_subscribers_s, log, clock_list)
        period = 1.0 / clock_hz if publish_clock else float("inf")
        topic_pub = {c.id: publishers[c.topic] for c in playable}
        while True:
            _play_pass(summary, reader, playable, topic_pub, clock_pub, origin, rate, period)
            if not loop:
                break
        _flush(publishers.values(), log)
        _linger_for_best_effort(node, list(publishers), log)
        return summary


#: Seconds the player stays after its last message while a best-effort subscriber is matched.
BEST_EFFORT_LINGER_S = 0.5


def _linger_for_best_effort(node, topics: list[str], log: Callable[[str], None],
                            linger_s: float = BEST_EFFORT_LINGER_S) -> bool:
    """Stay ``linger_s`` if a best-effort subscriber (the node's sensor-data default) reads any topic; whether it did.

    A best-effort reader acknowledges nothing, so :func:`_flush` cannot wait for it; a player that exits at
    once after its last message tears its writers down while the last frame may still be on its way, and the
    node never sees the end of the stream (the last frame of a replay went missing so).
    """
    try:
        best_effort = any(info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for topic in topics for info in node.get_subscriptions_info_by_topic(topic))
    except Exception:  # noqa: BLE001 - a graph query is best effort; lingering costs only time
        best_effort = True
    if best_effort:
        time.sleep(linger_s)
    return best_effort


def _flush(publishers, log: Callable[[str], None], timeout_s: float = 2.0) -> None:
    """Wait (bounded) until reliable subscribers acknowledged everything.

    Exiting right after the last publish drops the final messages otherwise.
    """
    deadline = time.monotonic() + timeout_s
    for pub in publishers:
        left = max(0.0, deadline - time.monotonic())
        if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            log(f"{pub.topic_name}: not all messages acknowledged within {timeout_s:g} s (a subscriber left?)")


def _play_pass(
    summary: PlaySummary,
    reader: Reader,
    connections: list,
    topic_pub: dict,
    clock_pub,  # Publisher | None
    origin: int,
    rate: float,
    period: float,
) -> None:
    """One pass over the bag from ``origin``: sleep to each message's slot, publish its bytes."""
    summary.passes += 1
    scale = 1e-9 / rate  # wall seconds per bag nanosecond
    wall0 = time.monotonic()
    next_tick = wall0 + period
    last_clock = -1
    last_t = origin

    def clock(t_ns: int) -> None:
        nonlocal last_clock
        if clock_pub is not None and t_ns > last_clock:
            clock_pub.publish(_clock_message(t_ns))
            summary.clock_messages += 1
            last_clock = t_ns

    try:
        clock(origin)
        for conn, t_ns, data in reader.messages(connections=connections, start=origin):
            due = wall0 + (t_ns - origin) * scale
            while True:
                now = time.monotonic()
                if now >= next_tick:
                    clock(min(origin + int((now - wall0) / scale), t_ns))
                    next_tick = max(next_tick + period, now)  # no burst of ticks after a stall
                if now >= due:
                    break
                time.sleep(max(0.0, min(due, next_tick) - now))
            clock(t_ns)
            topic_pub[conn.id].publish(data if isinstance(data, bytes) else bytes(data))
            summary.lateness_s.append(time.monotonic() - due)
            summary.messages += 1
            last_t = t_ns
    finally:
        summary.bag_seconds += (last_t - origin) / 1e9
        summary.wall_seconds += time.monotonic() - wall0
