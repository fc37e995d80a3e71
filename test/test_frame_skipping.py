"""The node's overload rule (online/frame_skipping.py): of the frames one drain completes, the stale ones are
skipped and counted, the newest is predicted from complete windows."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pytest
from ros_tools_support import in_process_ros, scenario_states

from cpt_predictor.model.model_file import default_model_path, load_model
from cpt_predictor.online.frame_assembler import AssemblerConfig, FrameAssembler
from cpt_predictor.online.frame_skipping import frames_to_predict
from cpt_predictor.online.scene_predictor import predictor_for_zones
from cpt_predictor.online.warm_starts import StreamPredictor
from cpt_predictor.scene.scene import Scene


@dataclass
class _Frame:
    stamp_ms: int


def test_the_newest_frame_is_predicted_and_only_stale_ones_skipped():
    frames = [_Frame(t) for t in (1000, 1100, 1200, 1300)]
    ages = [320.0, 250.0, 90.0, 400.0]  # wall ms since the message that completed each was received
    keep, skip = frames_to_predict(frames, ages, max_lag_ms=200)
    assert [f.stamp_ms for f in keep] == [1200, 1300] and [f.stamp_ms for f in skip] == [1000, 1100]
    assert frames_to_predict(frames, ages, 10_000) == (frames, [])  # within the lag: all predicted
    assert frames_to_predict(frames[:1], [99_999.0], 0) == (frames[:1], [])  # alone: the newest, predicted
    keep, skip = frames_to_predict(frames, [5.0] * 4, 0)  # far behind: only the newest
    assert [f.stamp_ms for f in keep] == [1300] and len(skip) == 3
    assert frames_to_predict(frames, None, 0) == (frames, [])


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    return scenario_states(tmp_path_factory.mktemp("skip"))


def _assemble(scene, states) -> list:
    """Every frame the states complete, fed in one go (as one drain after a long stall)."""
    assembler = FrameAssembler(predictor_for_zones(scene.zones), AssemblerConfig(frame_quiet_ms=10_000))
    frames = []
    for st in states:
        frames += assembler.add(st, now_ns=0)
    return frames


def test_skipped_frames_still_fill_the_windows(scenario):
    files, states = scenario
    scene, model = Scene.from_map(files["map"]), load_model(default_model_path())
    frames = _assemble(scene, states)
    with_pairs = [i for i, f in enumerate(frames) if f.result.windows is not None]
    last = with_pairs[len(with_pairs) // 2]  # a drain that ended at a frame with pairs
    ages = [100.0 * (last - i) for i in range(last + 1)]  # one frame received every 100 ms, the node stalled
    keep, skip = frames_to_predict(frames[:last + 1], ages, 300)
    assert keep[-1] is frames[last] and len(skip) == last - 3  # the newest and the three within 300 ms
    stream, every = StreamPredictor(), StreamPredictor()
    for f in keep:
        skipped_pred = stream.predict(f.stamp_ms, f.result.keys, f.result.windows, model)
    for f in frames[:last + 1]:
        full_pred = every.predict(f.stamp_ms, f.result.keys, f.result.windows, model)
    # the predicted frame saw every sample (its windows are complete): the same pairs and, up to the solver's
    # accuracy (a start from three frames back instead of one), the same numbers
    assert len(skipped_pred) == len(full_pred) > 0
    np.testing.assert_allclose(skipped_pred.p_pass, full_pred.p_pass, atol=1e-6)


def test_the_node_skips_stale_frames_of_a_drain_and_counts_them(scenario):
    from rclpy.parameter import Parameter

    from cpt_predictor.ros.node import CptPredictorNode

    files, states = scenario
    with in_process_ros() as (context, nodes):
        node = CptPredictorNode(context=context, parameter_overrides=[
            Parameter("map_file", value=str(files["map"])), Parameter("max_frame_lag_ms", value=5),
            Parameter("frame_quiet_ms", value=10_000), Parameter("publish_typed", value=False),
            Parameter("publish_predicted_objects", value=False)])
        nodes.append(node)
        docs, diags = [], []
        node.pub_predictions.publish = lambda msg: docs.append(msg.data)
        node.pub_predictions.get_subscription_count = lambda: 1  # a listener: the document is built for one only
        node.pub_diag.publish = lambda msg: diags.append({kv.key: kv.value for kv in msg.status[0].values})
        frames = []
        for st in states:
            frames += node.assembler.add(st)
        frames = frames[:120]
        now = time.time_ns()
        node._publish_frames(frames[:1], [now])  # keeping up: one frame per drain, predicted
        # one drain of 119 frames received 10 ms apart up to now: only the newest predicted
        node._publish_frames(frames[1:], [now - 10_000_000 * (119 - i) for i in range(1, 120)])
        node._publish_diagnostics()
        assert len(docs) == 2 and f'"stamp":{frames[-1].stamp_ms / 1000.0}' in docs[-1]
        assert diags[-1]["frames_skipped"] == "118" and diags[-1]["frames_processed"] == "2"
