"""The ego vehicle's latest samples, and its state at a frame's stamp.

The ego comes from its own odometry, at any rate; the frame assembler joins it to every frame it
processes at the frame's stamp (:meth:`EgoBuffer.at`): interpolated between the two samples around
the stamp, or the nearest sample within ``sync_ms``, so the ego pairs like any tracked object.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

from cpt_predictor.formats.track_messages import ObjectState

#: Samples kept.
EGO_SAMPLES = 64


class EgoBuffer:
    """The ego's latest samples, in stamp order."""

    def __init__(self, sync_ms: int, size: int = EGO_SAMPLES) -> None:
        """``sync_ms``: how close a sample (or two around the stamp) must be to give the ego's state at a stamp."""
        self.sync_ms = sync_ms
        self.samples: deque[ObjectState] = deque(maxlen=size)

    def __bool__(self) -> bool:
        """Whether there is any sample."""
        return bool(self.samples)

    def problem(self, state: ObjectState, processed_ms: int | None, time_jump_ms: int) -> tuple[str, str] | None:
        """Why a new sample does not fit (``stale``: more than ``time_jump_ms`` behind the last processed
        frame, ``processed_ms``: no frame to come can use it; ``out_of_order_stamp``: at or before the last
        sample), or None.

        Not behind the newest *pending* frame: those wait for the ego, whose topic is drained apart from the
        tracker's (a node behind its input takes one topic's queue, then the other's), so the ego's samples
        of the waiting frames may come after the tracker's later frames: they are what completes them.
        """
        if processed_ms is not None and state.t_ms < processed_ms - time_jump_ms:
            return ("stale", f"ego stamp {state.t_ms} ms is more than {time_jump_ms} ms behind the last "
                    f"processed frame ({processed_ms} ms)")
        if self.samples and state.t_ms <= self.samples[-1].t_ms:
            return "out_of_order_stamp", f"ego stamp {state.t_ms} ms, last {self.samples[-1].t_ms} ms"
        return None

    def add(self, state: ObjectState) -> None:
        """Keep a sample (checked with :meth:`problem`)."""
        self.samples.append(state)

    def reaches(self, stamp: int) -> bool:
        """Whether a sample at or after ``stamp`` has come."""
        return bool(self.samples) and self.samples[-1].t_ms >= stamp

    def clear(self) -> None:
        """Forget every sample."""
        self.samples.clear()

    def at(self, stamp: int) -> ObjectState | None:
        """The ego's state at ``stamp``: interpolated between its samples around it, else the nearest in sync."""
        buf, sync = self.samples, self.sync_ms
        after = next((i for i, st in enumerate(buf) if st.t_ms >= stamp), None)
        if after is not None and after > 0 and buf[after].t_ms - buf[after - 1].t_ms <= 2 * sync:
            a, b = buf[after - 1], buf[after]
            w = (stamp - a.t_ms) / (b.t_ms - a.t_ms)
            turn = math.remainder(b.heading - a.heading, math.tau)
            speed = a.speed + w * (b.speed - a.speed)
            return ObjectState(a.object_id, stamp, a.x + w * (b.x - a.x), a.y + w * (b.y - a.y),
                               math.remainder(a.heading + w * turn, math.tau), speed, a.frame_id)
        near = min(buf, key=lambda st: abs(st.t_ms - stamp), default=None)
        if near is None or abs(near.t_ms - stamp) > sync:
            return None
        return dataclasses.replace(near, t_ms=stamp)
