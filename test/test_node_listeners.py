"""The node builds each output only while someone listens, and resumes as soon as a subscriber matches."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from ros_tools_support import free_domain

from cpt_predictor.data.tracks import read_tracks
from cpt_predictor.formats.track_messages import ObjectState
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=30.0, seed=7)), tmp_path_factory.mktemp("lis"))
    tracks = read_tracks(files["tracks"])
    order = np.argsort(tracks.timestamp_ms, kind="stable")
    states = [ObjectState(str(tracks.track_id[i]), int(tracks.timestamp_ms[i]), float(tracks.x[i]),
                          float(tracks.y[i]), float(tracks.psi_rad[i]), float(np.hypot(tracks.vx[i], tracks.vy[i])))
              for i in order]
    return files, states


def test_the_document_and_the_typed_output_are_built_only_for_a_listener(scenario, monkeypatch):
    import rclpy
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    import cpt_predictor.ros.node as node_module
    import cpt_predictor.ros.typed_predictions as typed_module
    from cpt_predictor.ros.node import CptPredictorNode

    files, states = scenario
    built = {"document": 0, "typed": 0}
    document, typed = node_module.predictions_document, typed_module.encode_pair_predictions

    def counted(key, fn):
        def wrapper(*args, **kwargs):
            built[key] += 1
            return fn(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(node_module, "predictions_document", counted("document", document))
    monkeypatch.setattr(typed_module, "encode_pair_predictions", counted("typed", typed))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain())
    node = listener = None
    try:
        node = CptPredictorNode(context=context, parameter_overrides=[
            Parameter("map_file", value=str(files["map"])), Parameter("frame_quiet_ms", value=10_000),
            Parameter("publish_predicted_objects", value=False)])
        frames = []
        for st in states:
            frames += node.assembler.add(st)
        with_pairs = [f for f in frames if f.result is not None and len(f.result.keys)]
        assert len(with_pairs) > 20
        node._publish_frames(with_pairs[:10])  # nobody listens: nothing built
        assert built == {"document": 0, "typed": 0} and node.predictions_published == 0
        assert node.frames_processed == 10

        from cpt_predictor_msgs.msg import PairPredictionArray

        listener = rclpy.create_node("listener", context=context)
        docs, pairs = [], []
        listener.create_subscription(String, node.pub_predictions.topic_name, lambda m: docs.append(m.data), 100)
        listener.create_subscription(PairPredictionArray, "/cpt_predictor/output/pairs", pairs.append, 100)
        deadline = time.monotonic() + 20
        while (node.pub_predictions.get_subscription_count() < 1
               or node.typed.publisher.get_subscription_count() < 1) and time.monotonic() < deadline:
            time.sleep(0.05)
        node._publish_frames(with_pairs[10:20])  # a listener: built and sent again
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        deadline = time.monotonic() + 20
        while (len(docs) < 10 or len(pairs) < 10) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert built == {"document": 10, "typed": 10} and node.predictions_published == 10
        assert [round(float(d.split('"stamp":')[1].split(",")[0]) * 1000) for d in docs] == [
            f.stamp_ms for f in with_pairs[10:20]]
        assert len(pairs) == 10 and all(len(m.pairs) > 0 for m in pairs)
    finally:
        for n in (listener, node):
            if n is not None:
                n.destroy_node()
        rclpy.try_shutdown(context=context)
