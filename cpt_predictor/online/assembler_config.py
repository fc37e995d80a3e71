"""The frame assembler's thresholds: :class:`AssemblerConfig` (the node's parameters of the same names).

Rules they tune: :mod:`cpt_predictor.online.frame_assembler` (frames, the time line),
:mod:`cpt_predictor.online.observation_checks` (one observation on its own) and
:mod:`cpt_predictor.online.ego_buffer` (the ego vehicle's samples).
"""

from __future__ import annotations

from dataclasses import dataclass

from cpt_predictor.formats.track_messages import MAP_FRAME


@dataclass(frozen=True)
class AssemblerConfig:
    """The assembler's thresholds (the node's parameters of the same names)."""

    #: The frame of every position; other frames are rejected.
    frame_id: str = MAP_FRAME
    #: (x0, y0, x1, y1): finite positions outside are rejected as off the map; None: no check.
    map_box: tuple[float, float, float, float] | None = None
    #: One in-order input stream (``odometry``): a later stamp completes the earlier frames.
    single_stream: bool = True
    #: A frame without an observation for this long (wall time) is complete.
    frame_quiet_ms: int = 10
    #: Stamps this far from the time line are off it (see the module's docstring).
    time_jump_ms: int = 1000
    #: Stamps this far ahead of the node's clock are rejected.
    max_stamp_ahead_ms: int = 1000
    #: Longer object ids are rejected (a tracker's ids are short; bounds the memory per object).
    max_object_id_len: int = 256
    #: An object's run off the line counts towards a jump once it has lasted this long (wall time) without
    #: an observation on the line: a real jump outlasts it, a fuzzer's burst between two frames does not.
    jump_confirm_ms: int = 300
    #: Held observations kept per object (consecutive, in order).
    max_held: int = 50
    #: An object silent for this long (wall time) is forgotten by the assembler (not by the predictor).
    forget_after_ms: int = 5000
    #: The ego vehicle's id ("" without an ego): its observations come through :meth:`FrameAssembler.add_ego`.
    ego_id: str = ""
    #: The ego joins a frame if it has a sample this close to the frame's stamp (or two around it).
    ego_sync_ms: int = 100
