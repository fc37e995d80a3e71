"""One observation on its own: what makes it unusable before any rule about time (the frame assembler's checks 1-3).

In order: the object id (``missing_object_id``, ``object_id_too_long``); the stamp (``zero_stamp``,
``stamp_ahead_of_clock`` when a clock is given); the values (``wrong_frame_id``,
``non_finite_pose`` / ``non_finite_speed`` of :func:`~cpt_predictor.online.predictor.value_problem`,
``off_map`` outside the configured map box).
"""

from __future__ import annotations

from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.online.assembler_config import AssemblerConfig
from cpt_predictor.online.predictor import value_problem


def observation_problem(state: ObjectState, cfg: AssemblerConfig, clock_ms: int | None) -> tuple[str, str] | None:
    """(reason, detail) if the observation itself is unusable, else None; ``clock_ms``: the node's clock or None."""
    oid, t = state.object_id, state.t_ms
    if not oid:
        return "missing_object_id", "an observation with an empty object id"
    if len(oid) > cfg.max_object_id_len:
        return "object_id_too_long", f"object id of {len(oid)} characters ({oid[:32]!r}...)"
    if t <= 0:
        return "zero_stamp", f"object {oid}: header stamp is zero (unset) or before the epoch"
    if clock_ms is not None and t > clock_ms + cfg.max_stamp_ahead_ms:
        return ("stamp_ahead_of_clock",
                f"object {oid}: stamp {t} ms is {t - clock_ms} ms ahead of the clock ({clock_ms} ms)")
    if state.frame_id != cfg.frame_id:
        return "wrong_frame_id", f"object {oid}: frame_id {state.frame_id!r}, expected {cfg.frame_id!r}"
    reason = value_problem(state)
    if reason is not None:
        return reason, f"object {oid}: x={state.x}, y={state.y}, heading={state.heading}, speed={state.speed}"
    if cfg.map_box is not None:
        x0, y0, x1, y1 = cfg.map_box
        if not (x0 <= state.x <= x1 and y0 <= state.y <= y1):
            return ("off_map", f"object {oid}: ({state.x:.1f}, {state.y:.1f}) is outside the map's area "
                    f"x {x0:.0f}..{x1:.0f}, y {y0:.0f}..{y1:.0f}")
    return None
