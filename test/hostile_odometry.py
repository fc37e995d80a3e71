"""A hostile neighbour on the odometry topic: ~RATE bad messages a second until killed (run as a process).

    python test/hostile_odometry.py TOPIC RATE SEED X Y [REAL_IDS...]

(X, Y): a point on the map, used where only the stamp (or one other field) is to be wrong.

Every message has at least one defect (the fault table's clock-fuzzing case): non-finite poses or
twists, zero stamps, stamps 10^4-10^9 s ahead of ``/clock`` or 30-3600 s behind it (when the clock
is that far in), wrong frames, positions off the map, 2,000-character or non-ASCII ids, the real
objects' ids with odd stamps, and byte blobs that are not messages.  Stamps follow ``/clock`` (the
replay's); nothing is sent before the first.  Prints the number of messages sent on exit.
"""

from __future__ import annotations

import math
import random
import signal
import sys
import time


def main() -> int:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    topic, rate, seed = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    on_map, real_ids = (float(sys.argv[4]), float(sys.argv[5])), sys.argv[6:] or ["1"]
    rng = random.Random(seed)
    rclpy.init()
    node = rclpy.create_node("hostile_odometry")
    pub = node.create_publisher(Odometry, topic, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    clock_ns = [0]
    node.create_subscription(Clock, "/clock", lambda m: clock_ns.__setitem__(0, m.clock.sec * 10**9 + m.clock.nanosec),
                             QoSProfile(depth=1))
    sent = [0]
    stop = [False]
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))

    def message() -> Odometry | bytes:
        now = clock_ns[0]
        kind = rng.randrange(11)
        if kind == 10:
            return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 400)))  # not a message
        m = Odometry()
        m.header.frame_id = "map"
        m.child_frame_id = rng.choice(real_ids)
        stamp = now
        m.pose.pose.position.x, m.pose.pose.position.y = 1e6 + rng.random(), 1e6  # off the map unless set below
        m.pose.pose.orientation.w = 1.0
        m.twist.twist.linear.x = 5.0
        if kind == 0:
            stamp = now + rng.randrange(10**13, 10**18)  # 10^4 .. 10^9 s ahead
            m.pose.pose.position.x, m.pose.pose.position.y = on_map  # on the map: only the stamp is wrong
        elif kind == 1:
            behind = rng.randrange(30 * 10**9, 3600 * 10**9)
            stamp = now - behind if now > behind else 0
            m.pose.pose.position.x, m.pose.pose.position.y = on_map
        elif kind == 2:
            stamp = 0
            m.pose.pose.position.x, m.pose.pose.position.y = on_map
        elif kind == 3:
            m.pose.pose.position.x = rng.choice([math.nan, math.inf, -math.inf])
        elif kind == 4:
            m.pose.pose.position.x, m.pose.pose.position.y = on_map
            m.twist.twist.linear.x = rng.choice([math.nan, math.inf])
        elif kind == 5:
            m.header.frame_id = rng.choice(["odom", "", "base_link"])
            m.pose.pose.position.x, m.pose.pose.position.y = on_map
        elif kind == 6:
            m.child_frame_id = "x" * 2000
            m.pose.pose.position.x, m.pose.pose.position.y = on_map
        elif kind == 7:
            m.child_frame_id = "\u00e9\u4e2d\u2603" * rng.randrange(1, 6)  # non-ASCII, and off the map
        elif kind == 8:
            m.pose.pose.orientation.w = 0.0  # a zero quaternion: no heading
            m.pose.pose.position.x, m.pose.pose.position.y = on_map
        # kind 9: just off the map
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(max(0, stamp), 10**9)
        m.header.stamp.sec = min(m.header.stamp.sec, 2**31 - 1)
        return m

    per_tick = max(1, round(rate / 100))
    try:
        next_t = time.monotonic()
        while not stop[0] and rclpy.ok():
            for _ in range(per_tick if clock_ns[0] else 0):
                pub.publish(message())
                sent[0] += 1
            next_t += 0.01
            rclpy.spin_once(node, timeout_sec=max(0.0, next_t - time.monotonic()))
    finally:
        print(sent[0], flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
