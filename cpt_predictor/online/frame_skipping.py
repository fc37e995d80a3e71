"""The node's rule when a frame's work exceeds the input period: predict the newest frame, skip the stale ones.

The node's work per frame has two parts: the assembler's (every observation into the histories and path
trackers, the predictor's pairs and windows: cheap, and never skipped, so the windows stay complete) and
the prediction's (the utilities, the decision, the three outputs: what grows with the pairs).  When input
comes faster than the predictions can go out, complete frames queue up in the subscription's queue and are
drained together: one drain can complete several frames.  Without a rule the node would predict them all,
fall further behind with every frame and publish ever older predictions.  The rule:

    Of the frames one drain completed, a frame is **skipped** (no prediction, no document) when a newer
    frame of the same drain is complete and the message that completed it was received (by the
    middleware: rmw's ``received_timestamp``) more than ``max_frame_lag_ms`` ago (wall time).

Wall time, not stamps: a replay at 8x runs 8 stamp-seconds a second, and a 40 ms hiccup of the machine
is then 320 ms of stamps, but only 40 ms of lag.  The age is a lower bound (the message that completed a
frame came after the frame's own last one; the drain's first message, taken by the executor without its
reception time, counts as received when the drain's next one was), so the rule never skips a frame
younger than ``max_frame_lag_ms``.  So the node always predicts the newest complete frame, never lags much
more than ``max_frame_lag_ms`` plus one drain's work behind the input, and keeps no queue of its own: the
backlog is what one drain takes.  The
skipped frames are counted (``frames_skipped`` in ``/diagnostics``) and warned about (throttled); a pair's
next predicted frame starts warm from its last predicted one if that is at most
:data:`~cpt_predictor.utility.trajectories.MAX_WARM_STEPS` steps back (:mod:`.warm_starts`).  A node that
keeps up completes one frame per drain and skips nothing; ``predict`` never skips.

Pure (no ROS): the node calls :func:`frames_to_predict` on each drain's frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

from cpt_predictor.online.frame_assembler import AssembledFrame

#: Default of the node's ``max_frame_lag_ms``: three periods of 10 Hz input.
MAX_FRAME_LAG_MS = 300

_Frame = TypeVar("_Frame", bound=AssembledFrame)


def frames_to_predict(frames: Sequence[_Frame], ages_ms: Sequence[float] | None, max_lag_ms: float
                      ) -> tuple[list[_Frame], list[_Frame]]:
    """(the frames to predict, the frames skipped) of one drain's completed ``frames`` (oldest first).

    ``ages_ms``: per frame, how long ago (wall ms) the message that completed it was received (None: no
    skipping).  The newest frame (by stamp) is always predicted.
    """
    if len(frames) <= 1 or ages_ms is None:
        return list(frames), []
    newest = max(f.stamp_ms for f in frames)
    keep, skip = [], []
    for f, age in zip(frames, ages_ms, strict=True):
        (skip if f.stamp_ms != newest and age > max_lag_ms else keep).append(f)
    return keep, skip
