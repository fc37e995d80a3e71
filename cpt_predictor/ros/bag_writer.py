"""Write an INTERACTION track table as a rosbag2 (sqlite3 or mcap) in one of the two input styles.

Messages are built with rclpy's own classes and serialized with ``rclpy.serialization`` (the bytes
any ROS 2 node receives); ``rosbags`` writes the storage and ``metadata.yaml`` (format version 9)
with the Jazzy message definitions and type hashes (the typestore of
:mod:`cpt_predictor.ros.custom_types`, which also knows ``cpt_predictor_msgs`` and
``autoware_perception_msgs``), so ``ros2 bag info/play`` read the result.
Topics, frames and stamps follow :mod:`cpt_predictor.formats.track_messages`; each message's bag (receive)
time equals its header stamp.  Rows are written in timestamp order, ties by track id.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer

from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.formats.autoware import TRACKED_OBJECTS_TOPIC, TRACKED_OBJECTS_TYPE
from cpt_predictor.formats.track_messages import ODOMETRY_TOPIC, ODOMETRY_TYPE, POSE_TYPE, STYLES, pose_topic, stamp_ns
from cpt_predictor.ros.custom_types import typestore as bag_typestore
from cpt_predictor.ros.messages import odometry_messages, pose_messages, tracked_objects_messages

STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}
#: The styles a bag can be written in: the node's three input styles.
BAG_STYLES = (*STYLES, "autoware")


def offered_qos(depth: int) -> Qos:
    """The QoS recorded as offered by the bag's publishers: reliable, volatile, keep-last ``depth``."""
    zero = QosTime(0, 0)  # "unspecified" = the rmw default (infinite)
    return Qos(
        QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE,
        zero, zero, QosLiveliness.AUTOMATIC, zero, False,
    )


@dataclass(frozen=True)
class BagSummary:
    """What :func:`write_track_bag` wrote."""

    path: Path
    storage: str
    style: str
    messages: int
    topics: int
    start_ns: int
    end_ns: int
    seconds: float

    @property
    def duration_s(self) -> float:
        """Recorded time span in seconds."""
        return (self.end_ns - self.start_ns) / 1e9


def write_track_bag(
    table: TrackTable, out: str | Path, *, storage: str = "sqlite3", style: str = "odometry"
) -> BagSummary:
    """Write every row of ``table`` as one message to a new rosbag2 directory ``out``.

    ``style`` is ``odometry`` (one ``nav_msgs/Odometry`` topic), ``pose`` (one
    ``geometry_msgs/PoseStamped`` topic per track) or ``autoware`` (one
    ``autoware_perception_msgs/TrackedObjects`` per stamp on Autoware's tracking topic).
    FileExistsError if ``out`` exists (bags are never overwritten); ValueError for an unknown
    style/storage or an empty table.
    """
    if style not in BAG_STYLES:
        raise ValueError(f"unknown style {style!r}; expected one of {sorted(BAG_STYLES)}")
    if storage not in STORAGES:
        raise ValueError(f"unknown storage {storage!r}; expected one of {sorted(STORAGES)}")
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists already (a bag is never overwritten); choose a new output directory")
    if len(table) == 0:
        raise ValueError(f"{table.source or 'track table'}: no rows to write")
    started = time.perf_counter()
    order = np.lexsort((table.track_id, table.timestamp_ms))
    tid = table.track_id[order]
    t_ns = stamp_ns(table.timestamp_ms[order])
    x, y, psi = table.x[order], table.y[order], table.psi_rad[order]
    typestore = bag_typestore()
    writer = Writer(out, version=Writer.VERSION_LATEST, storage_plugin=STORAGES[storage])
    writer.open()
    try:
        if style == "odometry":
            conn = writer.add_connection(
                ODOMETRY_TOPIC, ODOMETRY_TYPE, typestore=typestore, offered_qos_profiles=[offered_qos(1000)]
            )
            msgs = odometry_messages(tid, t_ns, x, y, psi, table.vx[order], table.vy[order])
            for t, msg in zip(t_ns.tolist(), msgs, strict=True):
                writer.write(conn, t, serialize_message(msg))
            topics = 1
        elif style == "autoware":
            conn = writer.add_connection(TRACKED_OBJECTS_TOPIC, TRACKED_OBJECTS_TYPE, typestore=typestore,
                                         offered_qos_profiles=[offered_qos(100)])
            written = 0
            for t, msg in tracked_objects_messages(tid, t_ns, x, y, psi, table.vx[order], table.vy[order]):
                writer.write(conn, t, serialize_message(msg))
                written += 1
            topics = 1
        else:
            conns = {}
            qos = [offered_qos(10)]
            for track in np.unique(tid).tolist():
                conns[track] = writer.add_connection(
                    pose_topic(track), POSE_TYPE, typestore=typestore, offered_qos_profiles=qos
                )
            for track, t, msg in zip(tid.tolist(), t_ns.tolist(), pose_messages(t_ns, x, y, psi), strict=True):
                writer.write(conns[track], t, serialize_message(msg))
            topics = len(conns)
    except BaseException:
        writer.abort()
        shutil.rmtree(out, ignore_errors=True)  # no half-written bag left behind
        raise
    writer.close()
    return BagSummary(
        out, storage, style, written if style == "autoware" else len(order), topics, int(t_ns[0]), int(t_ns[-1]),
        time.perf_counter() - started
    )
