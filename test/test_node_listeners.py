"""The node builds each output only while someone listens, and resumes as soon as a subscriber matches."""

from __future__ import annotations

import time

import pytest
from ros_tools_support import in_process_ros, scenario_states


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    return scenario_states(tmp_path_factory.mktemp("lis"))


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
    with in_process_ros() as (context, nodes):
        node = CptPredictorNode(context=context, parameter_overrides=[
            Parameter("map_file", value=str(files["map"])), Parameter("frame_quiet_ms", value=10_000),
            Parameter("publish_predicted_objects", value=False)])
        nodes.append(node)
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
        nodes.append(listener)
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
