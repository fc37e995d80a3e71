"""A node behind its input on sim time checks each queued message against the newest /clock received.

The node's clock moves when its executor runs rclpy's time source; a drain of a backlog runs first, so
with the clock read once per drain (or the node's clock alone) a loaded node rejected real observations
as ``stamp_ahead_of_clock`` and lost whole frames of a replay (test_node_equivalence's hostile run).
Here the node is held behind on purpose: its executor never runs while a player publishes 5 s of
/clock and odometry, then one drain takes the backlog.
"""

from __future__ import annotations

import time

import numpy as np
from ros_tools_support import in_process_ros

from cpt_predictor.scene.scene import Scene
from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario

STEPS = 51  # 5 s of 10 Hz stamps from 10 s, each after its /clock (as the replay sends them)


def test_a_drained_backlog_is_checked_against_the_newest_clock_not_the_one_before_the_drain(tmp_path):
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.time import Time
    from rosgraph_msgs.msg import Clock

    from cpt_predictor.ros.messages import odometry_messages
    from cpt_predictor.ros.node import CptPredictorNode

    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=5.0, seed=7)), tmp_path)
    x, y = Scene.from_map(files["map"]).zones[0].point
    with in_process_ros() as (context, nodes):
        node = CptPredictorNode(context=context, parameter_overrides=[
            Parameter("map_file", value=str(files["map"])), Parameter("use_sim_time", value=True),
            Parameter("input_reliability", value="reliable"), Parameter("frame_quiet_ms", value=10_000),
            Parameter("publish_typed", value=False), Parameter("publish_predicted_objects", value=False),
            Parameter("max_frame_lag_ms", value=3_600_000)])  # a drain of 5 s: predict every frame
        nodes.append(node)
        player = rclpy.create_node("player", context=context)
        nodes.append(player)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        clock_pub = player.create_publisher(Clock, "/clock", QoSProfile(depth=1))
        odom_pub = player.create_publisher(Odometry, node.odometry_topic, qos)
        sub = next(s for s in node.subscriptions if s.topic_name == node.odometry_topic)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def clock(t_ns: int) -> None:
            clock_pub.publish(Clock(clock=Time(nanoseconds=t_ns).to_msg()))

        # the node up and on the clock (its input matched, its clock at 10 s; two /clock readers: rclpy's
        # time source and the node's received clock)
        deadline = time.monotonic() + 60
        while not (odom_pub.get_subscription_count() and clock_pub.get_subscription_count() >= 2
                   and node.get_clock().now().nanoseconds == 10 * 10**9):
            assert time.monotonic() < deadline, "the node did not match the player or take its clock"
            clock(10 * 10**9)
            executor.spin_once(timeout_sec=0.05)
        # the node's executor stands still (a node busy elsewhere) while 5 s of clock and input come in
        stamps = 10 * 10**9 + 100_000_000 * np.arange(STEPS)
        msgs = list(odometry_messages(np.ones(STEPS, int), stamps, np.full(STEPS, x), np.full(STEPS, y),
                                      np.zeros(STEPS), np.full(STEPS, 0.5), np.zeros(STEPS)))
        for t_ns, m in zip(stamps.tolist(), msgs, strict=True):
            clock(t_ns)
            odom_pub.publish(m)
        assert odom_pub.wait_for_all_acked(Duration(seconds=30)), "the backlog never reached the node"
        time.sleep(0.2)  # the last /clock (best effort: no acknowledgement to wait for)
        assert node.get_clock().now().nanoseconds == 10 * 10**9  # the node's own clock still lags by 5 s
        with sub.handle:
            first = sub.handle.take_message(sub.msg_type, True)
        sub.callback(first[0])  # one drain of the whole backlog, as the executor would run it
        rejected = dict(node.assembler.rejected)
        processed = node.assembler.last_processed_ms
    assert "stamp_ahead_of_clock" not in rejected, rejected  # 40 of them with the clock of the drain's start
    assert not rejected, rejected
    assert processed == 10_000 + 100 * (STEPS - 1)  # every frame (complete once its one object came)
