"""The node's reporting helpers without a node: the warning throttle, the frames' time percentiles, the status."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from cpt_predictor.ros.node_diagnostics import FrameTimes, counted, predictor_status
from cpt_predictor.ros.processing_time import ProcessingTime
from cpt_predictor.ros.warning_throttle import WarningThrottle


def test_a_reason_is_warned_once_per_period_and_reasons_apart():
    throttle = WarningThrottle(60.0)
    assert throttle.due("off_map") and not throttle.due("off_map") and throttle.due("bad_stamp")
    assert WarningThrottle(0.0).due("x")


def test_frame_times_are_percentiles_of_the_kept_frames():
    times = FrameTimes()
    assert times.values()["cycle_time_p99_ms"] == 0.0 and times.values()["latency_max_ms"] == 0.0
    times.cycle_ms.extend(float(k) for k in range(1, 1101))  # the last 1000: 101..1100
    times.latency_ms.append(3.0)
    v = times.values()
    assert v["cycle_time_max_ms"] == 1100.0 and v["cycle_time_p50_ms"] == pytest.approx(600.5)
    assert (v["latency_p50_ms"], v["latency_p99_ms"]) == (3.0, 3.0)
    assert list(v) == ["cycle_time_p50_ms", "cycle_time_p99_ms", "cycle_time_max_ms",
                       "latency_p50_ms", "latency_p99_ms", "latency_max_ms"]


def test_the_status_warns_while_input_was_rejected():
    values = {"tracked_objects": 3, "active_pairs": 1, **counted("rejected", {"off_map": 2, "bad_id": 1})}
    ok = predictor_status("n", {"tracked_objects": 3, "active_pairs": 1}, 0, ProcessingTime(500.0, 1000.0))
    assert ok.level == DiagnosticStatus.OK and ok.message == "3 objects, 1 active pairs"
    bad = predictor_status("n", values, 3, ProcessingTime(500.0, 1000.0))
    assert bad.level == DiagnosticStatus.WARN and bad.message.endswith(", 3 inputs rejected")
    assert [(kv.key, kv.value) for kv in bad.values][2:] == [("rejected.bad_id", "1"), ("rejected.off_map", "2")]
