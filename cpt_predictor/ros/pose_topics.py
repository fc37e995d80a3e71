"""Input style ``pose``: one topic per object, found by name at run time and released when its object is gone.

A topic whose name matches ``pose_topic_regex`` (group 1: the object id) and that carries
``geometry_msgs/PoseStamped`` or ``nav_msgs/Odometry`` is subscribed at the next discovery round
(:meth:`PoseTopics.discover`, the node's timer); one of another type is reported once per set of
types (``wrong_message_type``).  A topic is released when its publishers are gone, or when its object
has sent and then been silent for ``release_s`` (a track that ended; if its publisher stays, the next
round subscribes again and keeps the subscription until the object sends and goes silent once more).
A topic that has not sent yet is kept: its object may appear later in the recording.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry


class PoseTopics:
    """The per-object topics of one node: discovered, subscribed, released."""

    def __init__(self, node: Any, regex: str, subscribe: Callable[[type, str, str], Any],
                 reject: Callable[[str, str], None], release_s: float) -> None:
        """``subscribe(message class, topic, object id)`` makes a subscription; ``reject(reason, detail)`` reports."""
        self.regex = re.compile(regex)
        if self.regex.groups < 1:
            raise ValueError("pose_topic_regex needs a group for the object id")
        self._node, self._subscribe, self._reject, self.release_s = node, subscribe, reject, release_s
        #: Subscribed topics, in the order they were found.
        self.subscriptions: dict[str, Any] = {}
        #: Per object id: when (monotonic s) its topic last delivered a message.
        self.last_seen: dict[str, float] = {}
        self._reported_types: dict[str, str] = {}

    def heard(self, object_id: str) -> None:
        """A message of ``object_id``'s topic came now."""
        self.last_seen[object_id] = time.monotonic()

    def discover(self) -> None:
        """Subscribe to new matching topics, release the ones whose objects are gone."""
        node = self._node
        try:
            now = time.monotonic()
            for name, types in node.get_topic_names_and_types():
                m = self.regex.match(name)
                if not m or name in self.subscriptions:
                    continue
                if "geometry_msgs/msg/PoseStamped" in types:
                    cls = PoseStamped
                elif "nav_msgs/msg/Odometry" in types:
                    cls = Odometry
                else:
                    if self._reported_types.get(name) != ",".join(types):
                        self._reported_types[name] = ",".join(types)
                        self._reject("wrong_message_type", f"{name} carries {types}, expected PoseStamped or Odometry")
                    continue
                self.subscriptions[name] = self._subscribe(cls, name, m.group(1))
            for name in list(self.subscriptions):
                oid = self.regex.match(name).group(1)
                seen = self.last_seen.get(oid)
                if node.count_publishers(name) == 0 or (seen is not None and now - seen > self.release_s):
                    node.destroy_subscription(self.subscriptions.pop(name))
                    self.last_seen.pop(oid, None)
        except Exception as exc:  # noqa: BLE001 - graph queries must never stop the node
            self._reject("discovery_error", f"{type(exc).__name__}: {exc}")
