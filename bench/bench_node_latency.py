"""Benchmark: latency of cpt_predictor_node from input in to prediction out, per input style, next to a trivial relay.

    .venv/bin/python bench/bench_node_latency.py [--objects 10 50 200] [--seconds 30] [--style odometry autoware]
                                                 [--ego] [--per-path 2] [--profile] [--domain N]

(The interface packages need not be on the paths: the script starts itself again with them, as
``scripts/ros_env.sh`` would set them.  A role process that fails before it is ready ends the run with
its name and the end of its log.)

Set-up per run (a fresh node each time, on a ROS domain of its own, localhost only):

* the map: the synthetic roundabout of ``cpt-predictor simulate`` (4 conflict zones);
* the objects: up to ``--per-path`` (default :data:`PER_PATH`) per reference path (8 paths: each
  zone's merging and circulating path) drive along it at 8 m/s, evenly spaced, so pairs form at
  every zone;
  an object that reaches the end of its path vanishes and a new one (new id) starts at the path's
  beginning.  Objects beyond what the paths hold are background traffic (slow circles in the map's
  corners, on no path): tracked but in no pair, as most objects of a busy scene;
* the input, at 10 Hz wall time (reliable; stamps = the frame's time), per ``--style``:
  ``odometry``: every object's ``nav_msgs/Odometry`` on ``/tracked_objects/odometry``, one burst per
  frame; ``autoware``: one ``autoware_perception_msgs/TrackedObjects`` per frame on
  ``/perception/object_recognition/tracking/objects`` (16-byte UUIDs, CAR with probability 1, the
  node's ``input_style:=autoware``);
* ``--ego``: each style also runs with the ego vehicle on (``use_ego_odometry``,
  ``~/input/ego_odometry:=/ego/odometry``):
  the first moving object is the ego, published as ``nav_msgs/Odometry`` (``child_frame_id``
  ``base_link``) on ``/ego/odometry`` just before the frame's tracker input, and left out of the
  tracker's stream;
* a relay process (this script with ``--relay STYLE``): a trivial rclpy node on the same input
  topics with the node's QoS, which publishes one ``std_msgs/String`` (the stamp) per frame as soon
  as the frame is complete by the same simple rule (odometry: a later stamp, or every object of the
  previous frame present, or ``frame_quiet_ms`` without a message; autoware: each message is a
  frame; with the ego: and the ego's sample at or after the stamp is in);
* a subscriber process (this script with ``--subscriber``) records the arrival time (monotonic
  clock) of every input message, of every predictions document and relay message, and the
  serialized size of each output (the JSON document, ``cpt_predictor_msgs/PairPredictionArray``,
  ``autoware_perception_msgs/PredictedObjects``) per stamp.

Latency of a frame = arrival of its predictions document (or relay message) - arrival of the
frame's last input message, both at the subscriber, which receives the input exactly as the node
and the relay do.  The relay's latency is what rclpy, the middleware and this machine cost any node
on this stream (a wake-up, a callback, one publication); the node's p99 minus the relay's p99 is the
node's own share (assembly, predictor, utilities, the three outputs).  Also shown: the node's
latency from the publisher's send time of the frame's last message (adds the input transport), the
node's own cycle time from ``/diagnostics``, and its CPU share.

``--profile`` runs the node under cProfile and prints its top functions by cumulative time.
Not part of the test suite (takes about 1 minute per style, ego setting and object count at 30 s).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import re
import selectors
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import machine_line  # noqa: E402  bench/machine.py, beside this script

HZ = 10.0
SPEED = 8.0
#: Objects per reference path (default): 2 on each of the 8 paths is busy traffic (pairs per frame like
#: the busiest frames of DR_USA_Roundabout_FT: mean 6, p99 24, at most 16 vehicles); 6 fills the paths.
PER_PATH = 2
STYLES = ("odometry", "autoware", "autoware_predicted")
ODOMETRY_TOPIC = "/tracked_objects/odometry"
TRACKED_OBJECTS_TOPIC = "/perception/object_recognition/tracking/objects"
UPSTREAM_TOPIC = "/perception/object_recognition/prediction/map_based/objects"
EGO_TOPIC = "/ego/odometry"
PREDICTIONS_TOPIC = "/cpt_predictor/predictions"
TYPED_TOPIC = "/cpt_predictor/pair_predictions"
PREDICTED_OBJECTS_TOPIC = "/cpt_predictor/predicted_objects"
RELAY_TOPIC = "/latency_relay/frames"
#: The node's ``frame_quiet_ms`` default; the relay closes a frame after as long without a message.
QUIET_MS = 10.0
#: The node's input QoS: sensor data, depth ``input_depth`` (default the node's, ``--input-depth``), reliable
#: (``input_reliability``).  The publisher's queue has the same depth.  1000 messages are 2 frames of 500 objects
#: in the odometry style: a node that falls behind by more loses the oldest messages there, before its overload
#: rule can skip them (counted since issue 20: ``input_lost``).  The relay's and the subscriber's queues hold a
#: whole run: they must lose nothing.
INPUT_DEPTH = 1000
DEEP_QUEUE = 50_000
#: The outputs whose serialized sizes are reported: key, topic, label.
OUTPUTS = (("json", PREDICTIONS_TOPIC, "JSON document"), ("typed", TYPED_TOPIC, "PairPredictionArray"),
           ("objects", PREDICTED_OBJECTS_TOPIC, "PredictedObjects"))
#: Serialized size (bytes) of a PredictedObjects without objects (encapsulation, header with frame "map", 0).
EMPTY_PREDICTED_OBJECTS = 24
_STAMP = re.compile(rb'"stamp":([0-9.eE+-]+)')


def _stamp_ms(raw: bytes) -> int:
    """The header stamp (ms) of a CDR message that starts with a std_msgs/Header."""
    sec, nsec = struct.unpack_from("<iI", raw, 4)  # CDR: 4-byte encapsulation, then header.stamp
    return sec * 1000 + (nsec + 500_000) // 1_000_000


def _cdr_string(raw: bytes, pos: int) -> tuple[str, int]:
    """The CDR string at ``pos`` (aligned to 4 from the data start), the position after it."""
    pos = 4 + ((pos - 4 + 3) & ~3)
    n = struct.unpack_from("<I", raw, pos)[0]
    return raw[pos + 4:pos + 3 + n].decode(), pos + 4 + n


def _input_qos(depth: int = INPUT_DEPTH):
    """The node's input QoS (sensor data, depth ``input_depth``, ``input_reliability:=reliable``)."""
    from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data

    qos = copy.copy(qos_profile_sensor_data)
    qos.depth = depth
    qos.reliability = ReliabilityPolicy.RELIABLE
    return qos


def _input_type(style: str) -> tuple[type, str]:
    if style == "autoware_predicted":
        from autoware_perception_msgs.msg import PredictedObjects

        return PredictedObjects, UPSTREAM_TOPIC
    if style == "autoware":
        from autoware_perception_msgs.msg import TrackedObjects

        return TrackedObjects, TRACKED_OBJECTS_TOPIC
    from nav_msgs.msg import Odometry

    return Odometry, ODOMETRY_TOPIC


def _raw_subscription(node, cls: type, topic: str, qos, on_raw):
    """A raw subscription whose callback takes every queued message at once (as the node's)."""
    sub = node.create_subscription(cls, topic, lambda raw: None, qos, raw=True)

    def drain(raw: bytes) -> None:
        on_raw(raw)
        with sub.handle:
            while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                on_raw(taken[0])

    sub.callback = drain
    return sub


# -- the object streams ---------------------------------------------------------------------------

def object_frames(scene, n_objects: int, frames: int, per_path: int = PER_PATH, seed: int = 0) -> list[list[tuple]]:
    """Per frame: (id, x, y, psi, vx, vy) of every object (see the module docstring)."""
    from cpt_predictor.scene.conflicts import ROLES

    rng = np.random.default_rng(seed)
    paths = [z.path(role) for z in scene.zones for role in ROLES]
    on_path = [0] * len(paths)
    for k in range(min(n_objects, per_path * len(paths))):
        on_path[k % len(paths)] += 1
    movers = []  # (path, s at frame 0, base id)
    next_id = 1
    for path, n in zip(paths, on_path, strict=True):
        lo, hi = path.s_start + 2.0, path.s_end - 2.0
        for j in range(n):
            movers.append((path, lo, hi, lo + (hi - lo) * j / max(n, 1) + rng.uniform(0, 2), next_id))
            next_id += 1
    n_background = n_objects - len(movers)
    x0, y0, x1, y1 = scene.bounds()
    centres = []
    for j in range(n_background):
        sx, sy = (1 if j % 2 else -1), (1 if (j // 2) % 2 else -1)
        centres.append((sx * rng.uniform(0.75, 0.95) * (x1 if sx > 0 else -x0),
                        sy * rng.uniform(0.75, 0.95) * (y1 if sy > 0 else -y0), rng.uniform(0, 2 * np.pi)))
    dt = 1.0 / HZ
    out = []
    for f in range(frames):
        t = f * dt
        rows = []
        for path, lo, hi, s0, base in movers:
            travelled = s0 - lo + SPEED * t
            lap, offset = divmod(travelled, hi - lo)
            s = lo + offset
            (x, y), psi = path.point_at(s), float(path.heading_at(s))
            rows.append((base + 1000 * int(lap), float(x), float(y), psi, SPEED * np.cos(psi), SPEED * np.sin(psi)))
        for j, (cx, cy, ph) in enumerate(centres):
            a = ph + 0.5 * t  # 3 m circles at 1.5 m/s
            psi = a + np.pi / 2
            rows.append((100_000 + j, cx + 3 * np.cos(a), cy + 3 * np.sin(a), float(psi),
                         1.5 * np.cos(psi), 1.5 * np.sin(psi)))
        out.append(rows)
    return out


# -- the relay process ------------------------------------------------------------------------------

def relay_main(style: str, ego: bool) -> int:
    """Publish one String (the stamp in ms) per input frame once it is complete; until SIGINT."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    # the frame being assembled: stamp, ids seen, ids of the previous frame, published, last arrival
    st = {"cur": None, "ids": set(), "prev": set(), "done": True, "last": 0.0, "ego": -math.inf}
    try:
        node = rclpy.create_node("latency_relay")
        pub = node.create_publisher(String, RELAY_TOPIC, 100)

        def emit() -> None:
            if not st["done"]:
                st["done"] = True
                pub.publish(String(data=str(st["cur"])))

        def check() -> None:
            if st["done"] or (ego and st["ego"] < st["cur"]):
                return
            if style != "odometry" or (st["prev"] and st["prev"] <= st["ids"]):
                emit()

        def on_odometry(raw: bytes) -> None:
            st["last"] = time.monotonic()
            t = _stamp_ms(raw)
            _, pos = _cdr_string(raw, 12)  # header.frame_id, then child_frame_id
            child, _ = _cdr_string(raw, pos)
            if st["cur"] is None or t > st["cur"]:
                emit()  # a later stamp completes the frame
                st.update(cur=t, prev=st["ids"], ids=set(), done=False)
            elif t < st["cur"]:
                return
            st["ids"].add(child)
            check()

        def on_tracked_objects(raw: bytes) -> None:
            st["last"] = time.monotonic()
            emit()
            st.update(cur=_stamp_ms(raw), done=False)
            check()

        def on_ego(raw: bytes) -> None:
            st["last"] = time.monotonic()
            st["ego"] = max(st["ego"], _stamp_ms(raw))
            if st["cur"] is not None:
                check()

        cls, topic = _input_type(style)
        qos = _input_qos(DEEP_QUEUE)  # the relay loses nothing in its queue
        _raw_subscription(node, cls, topic, qos, on_odometry if style == "odometry" else on_tracked_objects)
        if ego:
            _raw_subscription(node, Odometry, EGO_TOPIC, qos, on_ego)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        while pub.get_subscription_count() < 1 and not stop:
            ex.spin_once(timeout_sec=0.05)
        print("ready", flush=True)
        while not stop:
            ex.spin_once(timeout_sec=0.002)
            if not st["done"] and time.monotonic() - st["last"] > QUIET_MS / 1000:
                emit()  # frame_quiet_ms without a message
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


# -- the subscriber process -----------------------------------------------------------------------

def subscriber_main(out: str, style: str, ego: bool, markers: bool = False) -> int:
    """Record arrival times of input (per stamp: the last), documents, relay messages; output sizes; until SIGINT."""
    import rclpy
    from autoware_perception_msgs.msg import PredictedObjects
    from cpt_predictor_msgs.msg import PairPredictionArray
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    last_input: dict[int, float] = {}
    docs: dict[int, float] = {}
    relay: dict[int, float] = {}
    sizes: dict[str, dict[int, int]] = {key: {} for key, _, _ in OUTPUTS}
    pairs: dict[int, int] = {}
    texts: list[tuple[int, bytes]] = []
    objects_at: dict[int, float] = {}
    try:
        node = rclpy.create_node("latency_subscriber")
        qos = QoSProfile(depth=DEEP_QUEUE, reliability=ReliabilityPolicy.RELIABLE)  # every input message of a run

        def on_input(raw: bytes) -> None:
            last_input[_stamp_ms(raw)] = time.monotonic()

        def on_doc(raw: bytes) -> None:
            now = time.monotonic()
            m = _STAMP.search(raw, 0, 200)
            if m:
                t = round(float(m.group(1)) * 1000)
                docs[t] = now
                sizes["json"][t] = len(raw)
                texts.append((t, raw))

        def on_relay(raw: bytes) -> None:
            now = time.monotonic()
            n = struct.unpack_from("<I", raw, 4)[0]
            relay[int(raw[8:8 + n - 1])] = now

        def sizer(key: str):
            def on(raw: bytes) -> None:
                now = time.monotonic()
                t = _stamp_ms(raw)
                sizes[key][t] = len(raw)
                if key == "objects":
                    objects_at[t] = now
            return on

        cls, topic = _input_type(style)
        _raw_subscription(node, cls, topic, qos, on_input)
        if ego:
            _raw_subscription(node, Odometry, EGO_TOPIC, qos, on_input)
        node.create_subscription(String, PREDICTIONS_TOPIC, on_doc, qos, raw=True)
        node.create_subscription(String, RELAY_TOPIC, on_relay, qos, raw=True)
        node.create_subscription(PairPredictionArray, TYPED_TOPIC, sizer("typed"), qos, raw=True)
        node.create_subscription(PredictedObjects, PREDICTED_OBJECTS_TOPIC, sizer("objects"), qos, raw=True)
        if markers:  # like RViz: the node builds markers only while someone listens
            from visualization_msgs.msg import MarkerArray

            node.create_subscription(MarkerArray, "/cpt_predictor/markers", lambda raw: None, qos, raw=True)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        print("ready", flush=True)
        while not stop:
            ex.spin_once(timeout_sec=0.05)
        for t, raw in texts:  # after the run: the pair counts
            n = struct.unpack_from("<I", raw, 4)[0]
            pairs[t] = len(json.loads(raw[8:8 + n - 1].decode())["pairs"])
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    Path(out).write_text(json.dumps({"input": last_input, "docs": docs, "relay": relay, "pairs": pairs,
                                     "sizes": sizes, "objects_at": objects_at}))
    return 0


# -- one run ----------------------------------------------------------------------------------------

def input_messages(style: str, frames: list[list[tuple]], t0_ms: int, ego: bool) -> tuple[list, list]:
    """Per frame: the tracker's messages (odometry: one per object; autoware: one TrackedObjects) and the
    ego's Odometry (None without ``ego``: the first moving object is the ego, out of the tracker's stream)."""
    from cpt_predictor.ros.messages import odometry_message

    tracker, egos = [], []
    for f, rows in enumerate(frames):
        t_ns = (t0_ms + 100 * f) * 1_000_000
        if ego and rows:
            oid, x, y, psi, vx, vy = rows[0]
            m = odometry_message(oid, t_ns, x, y, psi, vx, vy)
            m.child_frame_id = "base_link"
            egos.append(m)
            rows = rows[1:]
        else:
            egos.append(None)
        if style == "odometry":
            tracker.append([odometry_message(*row[:1], t_ns, *row[1:]) for row in rows])
        elif style == "autoware_predicted":
            tracker.append([upstream_predicted_objects(rows, t_ns)])
        else:
            tracker.append([tracked_objects_message(rows, t_ns)])
    return tracker, egos


def tracked_objects_message(rows: list[tuple], t_ns: int):
    """One frame as ``autoware_perception_msgs/TrackedObjects`` (as test_node_av_stack builds it)."""
    from autoware_perception_msgs.msg import ObjectClassification, TrackedObject, TrackedObjects

    msg = TrackedObjects()
    msg.header.frame_id = "map"
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    car = [ObjectClassification(label=ObjectClassification.CAR, probability=1.0)]
    for oid, x, y, psi, vx, vy in rows:
        o = TrackedObject()
        o.object_id.uuid = list(int(oid).to_bytes(16, "big"))
        o.classification = car
        k = o.kinematics
        k.pose_with_covariance.pose.position.x = x
        k.pose_with_covariance.pose.position.y = y
        k.pose_with_covariance.pose.orientation.z = math.sin(psi / 2)
        k.pose_with_covariance.pose.orientation.w = math.cos(psi / 2)
        k.twist_with_covariance.twist.linear.x = math.hypot(vx, vy)
        k.orientation_availability = k.AVAILABLE
        msg.objects.append(o)
    return msg


def upstream_predicted_objects(rows: list[tuple], t_ns: int) -> bytes:
    """One frame as an upstream predictor's ``PredictedObjects`` (CDR bytes): every object a CAR with one
    straight constant-velocity path of 30 steps at 0.1 s, as a lane-following predictor would send."""
    from cpt_predictor.formats.predicted_objects_cdr import ObjectRecord, PathRecord, PredictedObjectsRecord, encode

    times = np.arange(1, 31) * 0.1
    objects = []
    for oid, x, y, psi, vx, vy in rows:
        qz, qw = math.sin(psi / 2), math.cos(psi / 2)
        poses = np.column_stack([x + vx * times, y + vy * times, np.zeros(30), np.zeros(30), np.zeros(30),
                                 np.full(30, qz), np.full(30, qw)])
        objects.append(ObjectRecord(uuid=int(oid).to_bytes(16, "big"), classification=[(1, 1.0)],
                                    pose=np.array([x, y, 0.0, 0.0, 0.0, qz, qw]),
                                    twist=np.array([math.hypot(vx, vy), 0.0, 0.0, 0.0, 0.0, 0.0]),
                                    paths=[PathRecord(poses, (0, 100_000_000), 1.0)],
                                    dimensions=np.array([4.5, 1.8, 1.5])))
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return encode(PredictedObjectsRecord(sec, nsec, "map", objects))


def wait_ready(proc: subprocess.Popen, role: str, log: Path, timeout_s: float = 60.0) -> None:
    """Wait for the ``ready`` line of a role process (the subscriber, the relay); a :class:`RuntimeError`
    naming the role, its exit status and the tail of its log if it ends, prints anything else or is silent
    for ``timeout_s``."""
    ready = selectors.DefaultSelector()
    ready.register(proc.stdout, selectors.EVENT_READ)
    line = proc.stdout.readline() if ready.select(timeout_s) else None
    ready.close()
    if line is not None and line.strip() == "ready":
        return
    if line == "":  # its stdout closed: it ended (or is ending)
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            pass
    status = (f"exited with status {proc.returncode}" if proc.poll() is not None
              else f"printed {line.strip()[:200]!r}" if line else f"said nothing for {timeout_s:g} s")
    tail = log.read_text(errors="replace").splitlines()[-15:] if log.exists() else []
    hint = ("\n(the interface packages: run scripts/bootstrap.sh, or source scripts/ros_env.sh)"
            if any("ModuleNotFoundError" in t or "ImportError" in t for t in tail) else "")
    raise RuntimeError(f"the {role} process {status} before it was ready; the end of {log}:\n"
                       + "\n".join(f"  {t}" for t in tail or ["(empty)"]) + hint)


def run_once(map_file: Path, scene, n_objects: int, seconds: float, workdir: Path, profile: bool,
             node_params: list[str], markers: bool, per_path: int, style: str = "odometry",
             ego: bool = False, input_depth: int = INPUT_DEPTH, domain: int | None = None) -> dict:
    """One node, one relay, one subscriber, ``seconds`` of ``n_objects`` at 10 Hz, on ROS domain ``domain``
    (None: a free one); the measured numbers."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor

    from cpt_predictor.formats.topics import remap_arguments
    from cpt_predictor.ros.demo_session import follow_diagnostics, free_domain, stop_processes

    domain = domain if domain is not None else free_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    n_frames = int(seconds * HZ)
    t0_ms = 10_000
    tracker, egos = input_messages(style, object_frames(scene, n_objects, n_frames, per_path), t0_ms, ego)
    tag = f"{style}{'_ego' if ego else ''}_{n_objects}"
    prof = workdir / f"node_{tag}.prof"
    node_cmd = [sys.executable, *(["-m", "cProfile", "-o", str(prof)] if profile else []), "-m",
                "cpt_predictor.ros.node", "--ros-args",
                *remap_arguments({"~/input/ego_odometry": EGO_TOPIC}), "-p", f"map_file:={map_file}",
                "-p", "input_reliability:=reliable", "-p", "diagnostics_period_s:=0.5",
                "-p", f"input_style:={style}", "-p", f"input_depth:={input_depth}",
                "-p", f"frame_quiet_ms:={QUIET_MS:g}"]
    if ego:
        node_cmd += ["-p", "use_ego_odometry:=true", "-p", "ego_reliability:=reliable"]
    for prm in node_params:
        node_cmd += ["-p", prm]
    sub_out = workdir / f"sub_{tag}.json"
    logs = {name: open(workdir / f"{name}_{tag}.log", "w") for name in ("node", "sub", "relay")}
    role = ["--role-style", style, *(["--role-ego"] if ego else [])]
    node = subprocess.Popen(node_cmd, stdout=logs["node"], stderr=subprocess.STDOUT, env=env)
    sub_cmd = [sys.executable, __file__, "--subscriber", str(sub_out), *role, *(["--markers"] if markers else [])]
    sub = subprocess.Popen(sub_cmd, stdout=subprocess.PIPE, stderr=logs["sub"], env=env, text=True)
    relay = subprocess.Popen([sys.executable, __file__, "--relay", *role], stdout=subprocess.PIPE,
                             stderr=logs["relay"], env=env, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    sent: dict[int, float] = {}
    try:
        wait_ready(sub, "subscriber", workdir / f"sub_{tag}.log")
        wait_ready(relay, "relay", workdir / f"relay_{tag}.log")
        me = rclpy.create_node("latency_publisher", context=ctx)
        cls, topic = _input_type(style)
        pub = me.create_publisher(cls, topic, _input_qos(input_depth))
        pubs = [pub]
        if ego:
            ego_pub = me.create_publisher(Odometry, EGO_TOPIC, _input_qos(input_depth))
            pubs.append(ego_pub)

        diag = follow_diagnostics(me)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(me)
        deadline = time.monotonic() + 60
        while not (all(p.get_subscription_count() >= 3 for p in pubs)
                   and int(diag.get("predictions_subscribers", 0)) >= 1):
            if time.monotonic() > deadline or node.poll() is not None:
                raise RuntimeError(f"node not ready; see {workdir}/node_{tag}.log")
            ex.spin_once(timeout_sec=0.05)
        time.sleep(0.5)
        cpu0, wall0 = _cpu_seconds(node.pid), time.monotonic()
        start = time.monotonic() + 0.1
        for f, (msgs, ego_msg) in enumerate(zip(tracker, egos, strict=True)):
            while (left := start + f / HZ - time.monotonic()) > 0:
                ex.spin_once(timeout_sec=min(left, 0.01))
            if ego_msg is not None:
                ego_pub.publish(ego_msg)
            for m in msgs:
                pub.publish(m)
            sent[t0_ms + 100 * f] = time.monotonic()
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        cpu_share = (_cpu_seconds(node.pid) - cpu0) / (time.monotonic() - wall0)
        final_diag = _settled_diagnostics(ex, diag, n_frames)
        me.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        stop_processes([sub, relay, node], grace_s=30.0)
        for f in logs.values():
            f.close()
    rec = json.loads(sub_out.read_text())
    inputs, docs, relayed, pairs = ({int(k): v for k, v in rec[key].items()}
                                    for key in ("input", "docs", "relay", "pairs"))
    stamps = sorted(set(docs) & set(inputs) & set(relayed))[10:]  # skip the first second (windows filling)
    lat = np.array([docs[t] - inputs[t] for t in stamps]) * 1000
    relay_lat = np.array([relayed[t] - inputs[t] for t in stamps]) * 1000
    e2e = np.array([docs[t] - sent[t] for t in stamps if t in sent]) * 1000
    objects_at = {int(k): v for k, v in rec.get("objects_at", {}).items()}
    objects_lat = np.array([objects_at[t] - inputs[t] for t in stamps if t in objects_at]) * 1000
    n_pairs = np.array([pairs.get(t, 0) for t in stamps], float)
    sizes = {}
    for key, _, _ in OUTPUTS:
        got = {int(k): v for k, v in rec["sizes"][key].items()}
        b = np.array([got[t] for t in stamps if t in got], float)
        p = np.array([pairs.get(t, 0) for t in stamps if t in got], float)
        sizes[key] = {"frames": int(b.size), "per_frame": float(b.mean()) if b.size else math.nan,
                      "max": float(b.max()) if b.size else math.nan,
                      "per_pair": float(b.sum() / p.sum()) if p.sum() else math.nan,
                      # bytes = fixed + marginal * pairs, least squares: what one more pair costs
                      "marginal": float(np.polyfit(p, b, 1)[0]) if b.size > 2 and np.ptp(p) > 0 else math.nan}
    result = {
        "style": style,
        "ego": ego,
        "objects": n_objects,
        "frames": len(stamps),
        "sent": len(sent),
        "missing_docs": len(set(sent) - set(docs)),
        # frames sent but neither published (a document received) nor skipped by the overload rule
        "unaccounted": len(set(sent) - set(docs)) - int(final_diag.get("frames_skipped", 0) or 0),
        "missing_relay": len(set(sent) - set(relayed)),
        "pairs_mean": float(n_pairs.mean()) if stamps else 0.0,
        "pairs_max": int(n_pairs.max()) if stamps else 0,
        "lat": lat,
        "relay": relay_lat,
        "e2e": e2e,
        "objects_lat": objects_lat,
        "sizes": sizes,
        "diag": final_diag,
        "cpu_share": cpu_share,
    }
    if profile and prof.exists():
        import pstats

        print(f"\n--- node profile, {tag} (cumulative time) ---")
        pstats.Stats(str(prof)).sort_stats("cumulative").print_stats(25)
    return result


def _settled_diagnostics(ex, diag: dict, n_frames: int, timeout_s: float = 15.0) -> dict:
    """The node's diagnostics once it has dealt with every frame sent: no frame pending and its counts
    (``frames_processed`` + ``frames_skipped``) unchanged over two reports in a row (at most ``timeout_s``).

    A report taken just after the last input (as before issue 20's node half) may predate the node's last
    drains: the frames those skipped were missing from the count (at 500 objects, 10 of 77 "lost" frames)."""
    def counts() -> tuple[int, int]:
        return int(diag.get("frames_processed", 0) or 0), int(diag.get("frames_skipped", 0) or 0)

    deadline = time.monotonic() + timeout_s
    seen: list[tuple[int, int]] = []
    while time.monotonic() < deadline:
        before = dict(diag)
        while diag == before and time.monotonic() < deadline:  # the next report
            ex.spin_once(timeout_sec=0.05)
        seen.append(counts())
        if (int(diag.get("pending_frames", 0) or 0) == 0 and len(seen) >= 2 and seen[-1] == seen[-2]) \
                or sum(seen[-1]) >= n_frames:
            break
    return dict(diag)


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` (Linux /proc), in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _pct(a: np.ndarray) -> str:
    if not a.size:
        return "       -        -        -"
    return f"{np.percentile(a, 50):8.1f} {np.percentile(a, 99):8.1f} {a.max():8.1f}"


def _p(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else math.nan


def _bytes(x: float) -> str:
    return f"{round(x):8d}" if math.isfinite(x) else "       -"  # an int: no "-0"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, nargs="+", default=[10, 50, 200])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of 10 Hz input per run")
    ap.add_argument("--style", nargs="+", choices=STYLES, default=list(STYLES),
                    help="input styles, one run each (default: both, one after the other)")
    ap.add_argument("--ego", action="store_true", help=f"also run each style with the ego vehicle on {EGO_TOPIC}")
    ap.add_argument("--profile", action="store_true", help="run the node under cProfile, print its top functions")
    ap.add_argument("--out", help="keep logs and profiles here (default: a temporary directory)")
    ap.add_argument("--node-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="extra node parameter, e.g. executor:=events (repeatable)")
    ap.add_argument("--per-path", type=int, default=PER_PATH, help=f"objects per reference path (default {PER_PATH})")
    ap.add_argument("--markers", action="store_true", help="also subscribe to ~/markers (as RViz would)")
    ap.add_argument("--input-depth", type=int, default=INPUT_DEPTH,
                    help=f"the node's input_depth and the publisher's queue (default {INPUT_DEPTH}, the node's)")
    ap.add_argument("--domain", type=int, choices=range(0, 102), metavar="0..101",
                    help="the ROS domain of every run (default: a free one per run)")
    ap.add_argument("--subscriber", metavar="OUT.json", help=argparse.SUPPRESS)
    ap.add_argument("--relay", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--role-style", choices=STYLES, default="odometry", help=argparse.SUPPRESS)
    ap.add_argument("--role-ego", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.subscriber:
        return subscriber_main(args.subscriber, args.role_style, args.role_ego, args.markers)
    if args.relay:
        return relay_main(args.role_style, args.role_ego)

    from cpt_predictor.scene.scene import Scene
    from cpt_predictor.simulate.map_builder import write_map
    from cpt_predictor.simulate.scenario import build_map

    workdir = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="cpt_bench_"))
    workdir.mkdir(parents=True, exist_ok=True)
    map_file = workdir / "map.osm"
    write_map(build_map("roundabout"), map_file)
    scene = Scene.from_map(map_file)
    print(f"machine: {machine_line()}")
    print(f"map: synthetic roundabout, {len(scene.zones)} conflict zones; {args.seconds:g} s at {HZ:g} Hz per run; "
          f"work directory {workdir}")
    print(f"node parameters: {' '.join(args.node_param) or 'defaults'}, input_depth {args.input_depth}; markers "
          f"{'subscribed (built and sent)' if args.markers else 'not subscribed (not built)'}")
    print(f"objects: up to {args.per_path} per reference path ({args.per_path * 2 * len(scene.zones)} in all), "
          f"the rest background traffic on no path; with the ego, the first of them is the ego")
    results = [run_once(map_file, scene, n, args.seconds, workdir, args.profile, args.node_param, args.markers,
                        args.per_path, style, ego, args.input_depth, args.domain)
               for style in args.style for ego in ((False, True) if args.ego else (False,)) for n in args.objects]
    print("\nlatency (ms): arrival of the predictions document (node) or of the relay's message - arrival of the "
          "frame's last input message (subscriber); node share = node p99 - relay p99")
    print("style    ego objects frames pairs/frame |     node p50   p99   max |    relay p50   p99   max | node share "
          "| node from publish p99 | node cycle p50 p99 | tracked | node CPU")
    for r in results:
        d, a, b = r["diag"], r["lat"], r["relay"]
        missing = [f"{r[k]} frames without {what}" for k, what in (("missing_docs", "a document"),
                                                                    ("missing_relay", "a relay message")) if r[k]]
        if int(d.get("frames_skipped", 0) or 0):
            missing.append(f"{d['frames_skipped']} skipped by the node's overload rule (max_frame_lag_ms)")
        if r["missing_docs"]:
            missing.append(f"{r['unaccounted']} neither published nor skipped (node: {d.get('frames_processed', '?')} "
                           f"frames processed of {r['sent']} sent)")
        if int(d.get("input_lost", 0) or 0):
            missing.append(f"{d['input_lost']} input messages lost in the node's queue (input_lost)")
        print(f"{r['style']:8s} {'on ' if r['ego'] else 'off'} {r['objects']:7d} {r['frames']:6d} "
              f"{r['pairs_mean']:6.1f} ({r['pairs_max']:3d}) | {_p(a, 50):12.1f} {_p(a, 99):5.1f} "
              f"{(a.max() if a.size else math.nan):5.1f} | {_p(b, 50):12.1f} {_p(b, 99):5.1f} "
              f"{(b.max() if b.size else math.nan):5.1f} | {_p(a, 99) - _p(b, 99):10.1f} | {_p(r['e2e'], 99):21.1f} | "
              f"{float(d.get('cycle_time_p50_ms', 'nan')):10.1f} {float(d.get('cycle_time_p99_ms', 'nan')):5.1f} | "
              f"{d.get('tracked_objects', '?'):>7} | {100 * r['cpu_share']:4.0f} % of a core"
              + (f"  ({'; '.join(missing)})" if missing else ""))
    print("\nPredictedObjects latency (ms; every object of the frame; the companion's whole output): arrival of "
          "~/output/objects - arrival of the frame's last input message")
    print("style              ego objects |  p50   p99   max | minus relay p99")
    for r in results:
        a = r["objects_lat"]
        print(f"{r['style']:18s} {'on ' if r['ego'] else 'off'} {r['objects']:7d} | {_p(a, 50):4.1f} {_p(a, 99):5.1f} "
              f"{(a.max() if a.size else math.nan):5.1f} | {_p(a, 99) - _p(r['relay'], 99):6.1f}")
    print("\noutput size (bytes, serialized CDR, per frame mean / per pair = total / total pairs / per extra pair = "
          "least-squares slope over the frames)")
    print("style    ego objects | " + " | ".join(f"{label:>26s}" for _, _, label in OUTPUTS))
    for r in results:
        cells = [f"{_bytes(s['per_frame'])} {_bytes(s['per_pair'])} {_bytes(s['marginal'])}"
                 for s in (r["sizes"][key] for key, _, _ in OUTPUTS)]
        print(f"{r['style']:8s} {'on ' if r['ego'] else 'off'} {r['objects']:7d} | "
              + " | ".join(f"{c:>26s}" for c in cells))
    empty = [f"{r['style']}{' +ego' if r['ego'] else ''} {r['objects']}" for r in results
             if r["sizes"]["objects"]["max"] <= EMPTY_PREDICTED_OBJECTS]
    if empty:
        print(f"PredictedObjects carried no objects ({', '.join(empty)}): the node sends a target only with its "
              "two modes (publish_modes, the model's s_pass/s_yield)")
    notes = []
    for r in results:
        counts = [f"{k} {v}" for k, v in sorted(r["diag"].items())
                  if k.startswith(("rejected.", "skipped.")) and str(v) not in ("0", "")]
        if counts:
            notes.append(f"{r['style']}{' +ego' if r['ego'] else ''} {r['objects']}: {', '.join(counts)}")
    if notes:
        print("\nrejected / skipped input (node diagnostics): " + "; ".join(notes))
    print(f"\nmachine at the end: {machine_line()}")
    return 0


def _with_interfaces_or_exec() -> None:
    """Start this script again with the interface packages on the paths if they are not (the shell did not
    source scripts/ros_env.sh): their libraries are found only by a process started with them."""
    from cpt_predictor.ros.interface_paths import with_interfaces

    env = with_interfaces(dict(os.environ))
    if env != os.environ and "CPT_BENCH_INTERFACES" not in os.environ:
        env["CPT_BENCH_INTERFACES"] = "1"  # once: never a loop
        os.execve(sys.executable, [sys.executable, __file__, *sys.argv[1:]], env)


if __name__ == "__main__":
    _with_interfaces_or_exec()
    try:
        sys.exit(main())
    except RuntimeError as exc:  # a process of the run failed: what and where, not a traceback
        print(f"bench_node_latency: error: {exc}", file=sys.stderr)
        sys.exit(1)
