"""Benchmark: latency of cpt_predictor_node from pose in to prediction out, for 10, 50 and 200 objects at 10 Hz.

    .venv/bin/python bench/bench_node_latency.py [--objects 10 50 200] [--seconds 30] [--per-path 2] [--profile]

Set-up per object count (a fresh node each time, on a ROS domain of its own, localhost only):

* the map: the synthetic roundabout of ``cpt-predictor simulate`` (4 conflict zones);
* the objects: up to ``--per-path`` (default :data:`PER_PATH`) per reference path (8 paths: each
  zone's merging and circulating path) drive along it at 8 m/s, evenly spaced, so pairs form at
  every zone;
  an object that reaches the end of its path vanishes and a new one (new id) starts at the path's
  beginning.  Objects beyond what the paths hold are background traffic (slow circles in the map's
  corners, on no path): tracked but in no pair, as most objects of a busy scene;
* this process publishes every object's ``nav_msgs/Odometry`` on ``/tracked_objects/odometry`` at
  10 Hz wall time (reliable; stamps = the frame's time), one burst per frame;
* a subscriber process (this script with ``--subscriber``) records the arrival time (monotonic
  clock) of every input message and of every predictions document.

Latency of a frame = arrival of its predictions document - arrival of the frame's last input
message, both at the subscriber, which receives the input exactly as the node does: the node's
processing (assembly, predictor, utilities, JSON, markers) plus the output's transport.  Also shown:
the same from the publisher's send time of the frame's last message (adds the input transport),
and the node's own numbers from ``/diagnostics`` (cycle time = processing of a frame).

``--profile`` runs the node under cProfile and prints its top functions by cumulative time.
Not part of the test suite (takes about 2 minutes).
"""

from __future__ import annotations

import argparse
import json
import os
import re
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
ODOMETRY_TOPIC = "/tracked_objects/odometry"
PREDICTIONS_TOPIC = "/cpt_predictor/predictions"
_STAMP = re.compile(rb'"stamp":([0-9.eE+-]+)')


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


# -- the subscriber process -----------------------------------------------------------------------

def subscriber_main(out: str, markers: bool = False) -> int:
    """Record arrival times of input messages (per stamp: the last) and predictions documents; until SIGINT."""
    import rclpy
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
    pairs: dict[int, int] = {}
    texts: list[tuple[int, bytes]] = []
    try:
        node = rclpy.create_node("latency_subscriber")
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)

        def on_input(raw: bytes) -> None:
            now = time.monotonic()
            sec, nsec = struct.unpack_from("<iI", raw, 4)  # CDR: 4-byte encapsulation, then header.stamp
            last_input[sec * 1000 + (nsec + 500_000) // 1_000_000] = now

        def on_doc(raw: bytes) -> None:
            now = time.monotonic()
            m = _STAMP.search(raw, 0, 200)
            if m:
                t = round(float(m.group(1)) * 1000)
                docs[t] = now
                texts.append((t, raw))

        sub = node.create_subscription(Odometry, ODOMETRY_TOPIC, on_input, qos, raw=True)

        def drain(raw: bytes) -> None:  # take every queued message at once: arrival times stay prompt
            on_input(raw)
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                    on_input(taken[0])

        sub.callback = drain
        node.create_subscription(String, PREDICTIONS_TOPIC, on_doc, qos, raw=True)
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
    Path(out).write_text(json.dumps({"input": last_input, "docs": docs, "pairs": pairs}))
    return 0


# -- one run ----------------------------------------------------------------------------------------

def run_once(map_file: Path, scene, n_objects: int, seconds: float, workdir: Path, profile: bool,
             node_params: list[str], markers: bool, per_path: int) -> dict:
    """One node, one subscriber, ``seconds`` of ``n_objects`` at 10 Hz; the measured numbers."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from cpt_predictor.ros.demo_session import follow_diagnostics, free_domain, stop_processes
    from cpt_predictor.ros.messages import odometry_message

    domain = free_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    n_frames = int(seconds * HZ)
    frames = object_frames(scene, n_objects, n_frames, per_path)
    t0_ms = 10_000
    messages = [[odometry_message(oid, (t0_ms + 100 * f) * 1_000_000, x, y, psi, vx, vy)
                 for oid, x, y, psi, vx, vy in rows] for f, rows in enumerate(frames)]
    prof = workdir / f"node_{n_objects}.prof"
    node_cmd = [sys.executable, *(["-m", "cProfile", "-o", str(prof)] if profile else []), "-m",
                "cpt_predictor.ros.node", "--ros-args", "-p", f"map_file:={map_file}",
                "-p", "input_reliability:=reliable", "-p", "diagnostics_period_s:=0.5"]
    for prm in node_params:
        node_cmd += ["-p", prm]
    sub_out = workdir / f"sub_{n_objects}.json"
    logs = {name: open(workdir / f"{name}_{n_objects}.log", "w") for name in ("node", "sub")}
    node = subprocess.Popen(node_cmd, stdout=logs["node"], stderr=subprocess.STDOUT, env=env)
    sub_cmd = [sys.executable, __file__, "--subscriber", str(sub_out), *(["--markers"] if markers else [])]
    sub = subprocess.Popen(sub_cmd, stdout=subprocess.PIPE, stderr=logs["sub"], env=env, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    sent: dict[int, float] = {}
    try:
        assert sub.stdout.readline().strip() == "ready"
        me = rclpy.create_node("latency_publisher", context=ctx)
        reliable = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        pub = me.create_publisher(Odometry, ODOMETRY_TOPIC, reliable)

        diag = follow_diagnostics(me)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(me)
        deadline = time.monotonic() + 60
        while not (pub.get_subscription_count() >= 2 and int(diag.get("predictions_subscribers", 0)) >= 1):
            if time.monotonic() > deadline or node.poll() is not None:
                raise RuntimeError(f"node not ready; see {workdir}/node_{n_objects}.log")
            ex.spin_once(timeout_sec=0.05)
        time.sleep(0.5)
        cpu0, wall0 = _cpu_seconds(node.pid), time.monotonic()
        start = time.monotonic() + 0.1
        for f, msgs in enumerate(messages):
            while (left := start + f / HZ - time.monotonic()) > 0:
                ex.spin_once(timeout_sec=min(left, 0.01))
            for m in msgs:
                pub.publish(m)
            sent[t0_ms + 100 * f] = time.monotonic()
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        cpu_share = (_cpu_seconds(node.pid) - cpu0) / (time.monotonic() - wall0)
        final_diag = dict(diag)
        me.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        stop_processes([sub, node], grace_s=30.0)
        for f in logs.values():
            f.close()
    rec = json.loads(sub_out.read_text())
    inputs = {int(k): v for k, v in rec["input"].items()}
    docs = {int(k): v for k, v in rec["docs"].items()}
    pairs = {int(k): v for k, v in rec["pairs"].items()}
    stamps = sorted(set(docs) & set(inputs))[10:]  # skip the first second (windows filling)
    lat = np.array([docs[t] - inputs[t] for t in stamps]) * 1000
    e2e = np.array([docs[t] - sent[t] for t in stamps if t in sent]) * 1000
    result = {
        "objects": n_objects,
        "frames": len(stamps),
        "missing_docs": len(set(sent) - set(docs)),
        "pairs_mean": float(np.mean([pairs.get(t, 0) for t in stamps])) if stamps else 0.0,
        "pairs_max": max((pairs.get(t, 0) for t in stamps), default=0),
        "lat": lat,
        "e2e": e2e,
        "diag": final_diag,
        "cpu_share": cpu_share,
    }
    if profile and prof.exists():
        import pstats

        print(f"\n--- node profile, {n_objects} objects (cumulative time) ---")
        pstats.Stats(str(prof)).sort_stats("cumulative").print_stats(25)
    return result


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` (Linux /proc), in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _pct(a: np.ndarray) -> str:
    if not a.size:
        return "       -        -        -"
    return f"{np.percentile(a, 50):8.1f} {np.percentile(a, 99):8.1f} {a.max():8.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, nargs="+", default=[10, 50, 200])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of 10 Hz input per object count")
    ap.add_argument("--profile", action="store_true", help="run the node under cProfile, print its top functions")
    ap.add_argument("--out", help="keep logs and profiles here (default: a temporary directory)")
    ap.add_argument("--node-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="extra node parameter, e.g. executor:=events (repeatable)")
    ap.add_argument("--per-path", type=int, default=PER_PATH, help=f"objects per reference path (default {PER_PATH})")
    ap.add_argument("--markers", action="store_true", help="also subscribe to ~/markers (as RViz would)")
    ap.add_argument("--subscriber", metavar="OUT.json", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.subscriber:
        return subscriber_main(args.subscriber, args.markers)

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
    print(f"node parameters: {' '.join(args.node_param) or 'defaults'}; markers "
          f"{'subscribed (built and sent)' if args.markers else 'not subscribed (not built)'}")
    print(f"objects: up to {args.per_path} per reference path ({args.per_path * 2 * len(scene.zones)} in all), "
          f"the rest background traffic on no path")
    results = [run_once(map_file, scene, n, args.seconds, workdir, args.profile, args.node_param, args.markers,
                        args.per_path) for n in args.objects]
    print("\nlatency (ms): predictions document arrival - arrival of the frame's last input message (subscriber)")
    print("objects  frames  pairs/frame (mean, max)   p50      p99      max  | from publish: p50 p99 max"
          " | node cycle p50 p99 | tracked | node CPU")
    for r in results:
        d = r["diag"]
        print(f"{r['objects']:7d} {r['frames']:7d}   {r['pairs_mean']:8.1f} {r['pairs_max']:5d}        {_pct(r['lat'])}"
              f"  | {_pct(r['e2e'])} | {float(d.get('cycle_time_p50_ms', 'nan')):6.1f} "
              f"{float(d.get('cycle_time_p99_ms', 'nan')):6.1f} | {d.get('tracked_objects', '?'):>7} | "
              f"{100 * r['cpu_share']:4.0f} % of a core"
              + (f"  ({r['missing_docs']} frames without a document)" if r["missing_docs"] else ""))
    print(f"\nmachine at the end: {machine_line()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
