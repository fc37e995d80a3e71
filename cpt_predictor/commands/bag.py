"""``cpt-predictor bag``: convert an INTERACTION track file into a rosbag2 of tracked-object messages.

Styles and conventions: :mod:`cpt_predictor.formats.track_messages` (``odometry``: one
``/tracked_objects/odometry`` topic of ``nav_msgs/Odometry``; ``pose``: one
``/tracked_objects/track_<id>/pose`` topic of ``geometry_msgs/PoseStamped`` per track;
``autoware``: ``autoware_perception_msgs/TrackedObjects`` per stamp).
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``bag``."""
    parser.add_argument("--tracks", required=True, metavar="FILE.csv", help="INTERACTION vehicle_tracks_NNN.csv")
    parser.add_argument("--out", required=True, metavar="BAG_DIR", help="new rosbag2 directory (must not exist)")
    parser.add_argument("--storage", choices=("sqlite3", "mcap"), default="sqlite3", help="storage (default sqlite3)")
    parser.add_argument(
        "--style", choices=("odometry", "pose", "autoware"), default="odometry",
        help="input style of the node (default odometry; autoware: one TrackedObjects per stamp, needs the "
        "interface packages: source scripts/ros_env.sh)"
    )


def run(args: argparse.Namespace) -> int:
    """Read the track file (TrackFileError names the bad line) and write the bag."""
    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.ros.bag_writer import write_track_bag

    table = read_tracks(args.tracks)
    s = write_track_bag(table, args.out, storage=args.storage, style=args.style)
    print(
        f"{s.path}: {s.messages} messages on {s.topics} topic(s), {s.style} style, {s.storage}, "
        f"{s.duration_s:.1f} s recorded, written in {s.seconds:.2f} s"
    )
    return 0
