"""What the node reports on ``/diagnostics``: its status, the frames' times, the map-frame warning.

:class:`FrameTimes` keeps the last frames' cycle times and latencies (their percentiles go out);
:func:`predictor_status` makes the one ``DiagnosticStatus`` of the node's values (WARN while any input
was rejected; the processing-time rule of :mod:`cpt_predictor.ros.processing_time` over it);
:func:`map_frame_warning` says why no object is on the map.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from cpt_predictor.ros.processing_time import ProcessingTime
from cpt_predictor.scene.scene import Scene

#: Frames whose times the percentiles are over.
FRAME_TIMES_KEPT = 1000
#: Off-map observations without any on the map after which the node warns that the map's frame is wrong.
OFF_MAP_ALONE = 20


class FrameTimes:
    """The last :data:`FRAME_TIMES_KEPT` frames' cycle times (ms: the predictor's step, the rows, the publications)
    and latencies (ms: from the arrival of the frame's last message to the document's publication)."""

    def __init__(self) -> None:
        """No frame yet (the percentiles are 0)."""
        self.cycle_ms: deque[float] = deque(maxlen=FRAME_TIMES_KEPT)
        self.latency_ms: deque[float] = deque(maxlen=FRAME_TIMES_KEPT)

    def values(self) -> dict[str, float]:
        """``cycle_time_*`` and ``latency_*``: p50, p99 and max (ms)."""
        out: dict[str, float] = {}
        for name, kept in (("cycle_time", self.cycle_ms), ("latency", self.latency_ms)):
            times = np.array(kept) if kept else np.array([0.0])
            p50, p99 = np.percentile(times, [50, 99]).tolist()
            out.update({f"{name}_p50_ms": p50, f"{name}_p99_ms": p99, f"{name}_max_ms": float(times.max())})
        return out


def counted(prefix: str, counts: Mapping[str, int]) -> dict[str, int]:
    """``prefix.reason`` -> count, by reason."""
    return {f"{prefix}.{k}": v for k, v in sorted(counts.items())}


def predictor_status(name: str, values: Mapping[str, object], rejected: int, timing: ProcessingTime
                     ) -> DiagnosticStatus:
    """The node's status: ``values`` (``tracked_objects`` and ``active_pairs`` among them) as key-values, WARN
    while ``rejected`` > 0 inputs were rejected, and the processing-time rule's level and message over that."""
    st = DiagnosticStatus(name=f"{name}: predictor", hardware_id=name)
    st.level = DiagnosticStatus.WARN if rejected else DiagnosticStatus.OK
    st.message = f"{values['tracked_objects']} objects, {values['active_pairs']} active pairs" + (
        f", {rejected} inputs rejected" if rejected else "")
    if timing.level > 0:  # Autoware's predictor: WARN over the tolerance, ERROR for long
        st.level = max(st.level, bytes([timing.level]))
        st.message = f"{timing.message()}; {st.message}"
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return st


def map_frame_warning(scene: Scene, off_map: int) -> str:
    """Why no tracked object has been inside the map's bounds while ``off_map`` were off it."""
    x0, y0, x1, y1 = scene.bounds()
    placed = scene.coordinates.describe() if scene.coordinates is not None else "paths file"
    return (f"no tracked object has been inside the map's bounds yet "
            f"(x {x0:.0f}..{x1:.0f}, y {y0:.0f}..{y1:.0f} m, map coordinates from {placed}) "
            f"and {off_map} were off it: is the map in the tracker's frame? (Autoware maps: "
            "local_x / local_y; others: map_projector, map_origin_lat / map_origin_lon)")
