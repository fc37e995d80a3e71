"""``cpt-predictor replay``: play a rosbag2 into the ROS graph at recorded timing, publishing /clock.

Exits when the bag ends (or, with ``--loop``, on Ctrl-C / SIGTERM) and prints a summary to
stderr.  Timing, ``/clock`` and QoS: :mod:`cpt_predictor.ros.bag_player`.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``replay``."""
    parser.add_argument("bag", metavar="BAG_DIR", help="rosbag2 directory (with metadata.yaml)")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    parser.add_argument("--start", type=float, default=0.0, metavar="SECONDS", help="skip this much of the bag")
    parser.add_argument("--loop", action="store_true", help="start over at the end (time jumps back) until stopped")
    parser.add_argument(
        "--clock", action=argparse.BooleanOptionalAction, default=True, help="publish /clock (default: yes)"
    )
    parser.add_argument("--clock-hz", type=float, default=100.0, help="/clock rate in wall Hz (default 100)")
    parser.add_argument(
        "--wait-subscribers",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="before playing, wait up to this long for a subscriber on every topic (default: don't wait)",
    )
    parser.add_argument("--node-name", default="cpt_replay", help="name of the player's node (default cpt_replay)")
    parser.add_argument(
        "--remap",
        action="append",
        default=[],
        metavar="FROM:=TO",
        help="ROS remapping rule for the published topics, /clock included (repeatable), e.g. "
        "/tracked_objects/odometry:=/sim/odometry",
    )


def run(args: argparse.Namespace) -> int:
    """Start rclpy (own signal handling: Ctrl-C/SIGTERM end the run with a summary) and play the bag."""
    import signal
    import sys

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from cpt_predictor.ros.bag_player import PlaySummary, play_bag

    def stop(signum, frame):  # signal handler
        raise KeyboardInterrupt

    for rule in args.remap:
        if ":=" not in rule:
            raise ValueError(f"--remap expects FROM:=TO, got {rule!r}")
    ros_args = ["cpt-predictor"]
    if args.remap:
        ros_args += ["--ros-args", *[a for rule in args.remap for a in ("-r", rule)]]
    signal.signal(signal.SIGTERM, stop)
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    summary = PlaySummary()
    interrupted = False
    try:
        node = rclpy.create_node(args.node_name)
        try:
            play_bag(
                node,
                args.bag,
                rate=args.rate,
                start_s=args.start,
                loop=args.loop,
                publish_clock=args.clock,
                clock_hz=args.clock_hz,
                wait_subscribers_s=args.wait_subscribers,
                summary=summary,
            )
        except KeyboardInterrupt:
            interrupted = True
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    print(summary.text(args.rate) + (" (interrupted)" if interrupted else ""), file=sys.stderr)
    return 0 if (args.loop or not interrupted) else 130
