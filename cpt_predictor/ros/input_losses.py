"""Input messages lost before the node took them: gaps in the publisher's sequence numbers (no rclpy import).

A subscription's QoS history (``input_depth``, keep-last) holds at most that many messages: when the node
falls behind by more (at 500 objects per frame in the ``odometry`` style a 1000-message queue is two
frames), the middleware drops the oldest, and those frames are lost before the overload rule
(:mod:`cpt_predictor.online.frame_skipping`) can skip and count them.  rmw gives every taken message its
publisher's ``publication_sequence_number``; with one publisher on the topic, a jump in it is the number of
messages lost.  The node counts them (``input_lost`` in ``/diagnostics``) and warns, naming ``input_depth``.

The drain's first message (the executor's) comes without its sequence number; it is counted as received, so
the count stays exact at every message taken with one: ``lost = seq - reference - received since``.
"""

from __future__ import annotations


class SequenceGaps:
    """Messages lost on one subscription, from the sequence numbers of the messages taken."""

    def __init__(self) -> None:
        """Nothing seen yet."""
        self.lost = 0
        self._reference: int | None = None  # the sequence number of a message taken
        self._last = 0  # the newest sequence number taken
        self._received = 0  # messages received after the reference (with a number or without)
        self._lost_before = 0  # losses counted up to the reference

    def received(self, seq: int | None) -> None:
        """One message received: with its publisher's sequence number, or without (None, or 0: rmw gives none)."""
        if not seq:
            if self._reference is not None:
                self._received += 1
            return
        if self._reference is None or seq <= self._last:
            # the first number, or one that went back (another publisher, a restart): a new reference
            self._lost_before = self.lost
            self._reference, self._last, self._received = seq, seq, 0
            return
        self._received += 1
        self._last = seq
        self.lost = self._lost_before + max(0, seq - self._reference - self._received)

    def forget(self) -> None:
        """Stop counting until the next sequence number (e.g. while the topic has several publishers)."""
        self._lost_before = self.lost
        self._reference, self._received = None, 0
