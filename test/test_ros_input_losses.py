"""The input messages lost in the subscription's queue, counted from the publisher's sequence numbers."""

from cpt_predictor.ros.input_losses import SequenceGaps


def _count(seqs):
    gaps = SequenceGaps()
    for s in seqs:
        gaps.received(s)
    return gaps.lost


def test_a_gap_in_the_sequence_numbers_is_the_number_of_messages_lost():
    assert _count([8, 9, 10]) == 0
    assert _count([8, 9, 15]) == 5
    assert _count([8, 9, 15, 16, 20]) == 8


def test_messages_without_a_number_are_received_ones():
    # the drain's first message (the executor's) comes without its number: 10 and 13 were received
    assert _count([8, 9, None, 11, None, 13]) == 0
    assert _count([8, 9, None, 14]) == 3  # 10 received, 11-13 lost
    assert _count([None, None, 5, 6]) == 0  # before the first number nothing is known


def test_a_number_that_goes_back_starts_again_and_keeps_the_count():
    gaps = SequenceGaps()
    for s in (100, 101, 110):  # 8 lost
        gaps.received(s)
    for s in (1, 2, 5):  # a restarted publisher: 2 more lost
        gaps.received(s)
    assert gaps.lost == 10
    gaps.forget()
    for s in (900, 950):  # after forget(): counted from the next number on
        gaps.received(s)
    assert gaps.lost == 10 + 49


def test_the_node_counts_the_messages_its_input_queue_lost(tmp_path):
    """60 odometry messages through queues of 5 (the publisher's and the node's) while the node does not spin: 55 lost,
    counted (what it took before gave it the publisher's sequence numbers)."""
    import time

    import pytest

    rclpy = pytest.importorskip("rclpy")
    from ros_tools_support import in_process_ros

    from cpt_predictor.ros.messages import odometry_message
    from cpt_predictor.ros.node import CptPredictorNode
    from cpt_predictor.simulate.map_builder import write_map
    from cpt_predictor.simulate.scenario import build_map

    write_map(build_map("roundabout"), tmp_path / "map.osm")
    with in_process_ros() as (context, nodes):
        from rclpy.parameter import Parameter
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        node = CptPredictorNode(context=context, parameter_overrides=[
            Parameter("map_file", value=str(tmp_path / "map.osm")), Parameter("input_depth", value=5),
            Parameter("input_reliability", value="reliable"), Parameter("publish_typed", value=False),
            Parameter("publish_predicted_objects", value=False)])
        nodes.append(node)
        diags = []
        node.pub_diag.publish = lambda msg: diags.append({kv.key: kv.value for kv in msg.status[0].values})
        pub_node = rclpy.create_node("burst", context=context)
        nodes.append(pub_node)
        pub = pub_node.create_publisher(type(odometry_message(1, 0, 0.0, 0.0, 0.0, 1.0, 0.0)), node.odometry_topic,
                                        QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def spin(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.02)

        for i in range(2):  # taken: the node knows the publisher's sequence numbers from here on
            pub.publish(odometry_message(i + 1, 10_000_000_000, float(i), 0.0, 0.0, 5.0, 0.0))
        time.sleep(0.3)
        spin(0.5)
        for i in range(60):  # 60 objects of the next frame, nobody taking them: the last 5 stay
            pub.publish(odometry_message(i + 1, 10_100_000_000, float(i), 0.0, 0.0, 5.0, 0.0))
        time.sleep(1.0)
        spin(0.5)
        node._publish_diagnostics()
        assert diags[-1]["input_lost"] == "55"
