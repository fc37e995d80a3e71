"""``cpt-predictor echo``: a live table of the node's predictions (or raw JSON lines with --json).

Malformed documents are counted and warned about (throttled), never fatal.  Ends after
``--count`` valid documents, after ``--timeout`` seconds, or on Ctrl-C; exit status 1 if
``--count`` was not reached before ``--timeout``.  Schema: :mod:`cpt_predictor.formats.prediction_document`.
"""

from __future__ import annotations

import argparse

from cpt_predictor.formats.track_messages import PREDICTIONS_TOPIC


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``echo``."""
    parser.add_argument("--topic", default=PREDICTIONS_TOPIC, help=f"predictions topic (default {PREDICTIONS_TOPIC})")
    parser.add_argument("--count", type=int, default=None, metavar="N", help="exit after N valid documents")
    parser.add_argument("--timeout", type=float, default=None, metavar="S", help="exit after S seconds")
    parser.add_argument("--json", action="store_true", help="print each document as one raw JSON line")
    parser.add_argument("--explain", action="store_true",
                        help="under each pair its explanation: the two prospects, p_Iy, what decided")
    parser.add_argument(
        "--best-effort", action="store_true", help="subscribe best-effort (default reliable, as the node publishes)"
    )


def run(args: argparse.Namespace) -> int:
    """Start rclpy, echo, print a one-line summary to stderr."""
    import os
    import signal
    import sys

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from cpt_predictor.ros.predictions_echo import PredictionsEcho

    if args.count is not None and args.count < 1:
        raise ValueError(f"--count must be >= 1, got {args.count}")
    if args.timeout is not None and not args.timeout > 0:
        raise ValueError(f"--timeout must be > 0 seconds, got {args.timeout}")

    def stop(signum, frame):  # signal handler
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(f"cpt_echo_{os.getpid()}")
        echo = PredictionsEcho(node, args.topic, json_lines=args.json, explain=args.explain,
                               reliable=not args.best_effort)
        try:
            echo.run(args.count, args.timeout)
        except KeyboardInterrupt:
            pass
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    s = echo.summary
    print(f"echo {args.topic}: {s.documents} document(s), {s.malformed} malformed, {s.seconds:.1f} s", file=sys.stderr)
    if args.count is not None and not s.count_reached:
        print(f"echo: --count {args.count} not reached", file=sys.stderr)
        return 1
    return 0
