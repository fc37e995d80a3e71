"""Shared helpers of the test_ros_tools_* tests: small track tables, ROS subprocesses, a probe script."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from cpt_predictor.data.tracks import TrackTable
from cpt_predictor.ros.demo_session import domains_in_use
from cpt_predictor.ros.interface_paths import INTERFACES, with_interfaces  # noqa: F401  INTERFACES: for the tests

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cpt_predictor.cli"]
_rng = random.Random(os.getpid() ^ int(time.time()))


_domains_in_use = domains_in_use  # one implementation: the demo's


def free_domain() -> int:
    """A random ROS domain id in 10..101 that no process here uses right now (other helpers run ROS too)."""
    used = _domains_in_use()
    free = [d for d in range(10, 102) if d not in used]
    return _rng.choice(free or list(range(10, 102)))


@contextmanager
def in_process_ros() -> Iterator[tuple[Any, list[Any]]]:
    """An rclpy context of its own on a free domain, localhost only, for the tests that run the node in this
    process; yields ``(context, nodes)``: the nodes appended to ``nodes`` are destroyed and the context is shut
    down when the block ends, however it ends."""
    import rclpy

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain())
    nodes: list[Any] = []
    try:
        yield context, nodes
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def scenario_states(directory: Path, duration_s: float = 30.0, seed: int = 7) -> tuple[dict[str, Path], list[Any]]:
    """A simulated roundabout written to ``directory`` and its tracks as the node's observations in stamp order:
    ``(files, states)``."""
    from cpt_predictor.data.tracks import read_tracks
    from cpt_predictor.formats.track_messages import ObjectState
    from cpt_predictor.simulate import ScenarioConfig, simulate_scenario, write_scenario

    files = write_scenario(simulate_scenario(ScenarioConfig(duration_s=duration_s, seed=seed)), directory)
    tracks = read_tracks(files["tracks"])
    order = np.argsort(tracks.timestamp_ms, kind="stable")
    states = [ObjectState(str(tracks.track_id[i]), int(tracks.timestamp_ms[i]), float(tracks.x[i]),
                          float(tracks.y[i]), float(tracks.psi_rad[i]), float(np.hypot(tracks.vx[i], tracks.vy[i])))
              for i in order]
    return files, states


def ros_env(domain: int | None = None) -> dict[str, str]:
    """Environment for a ROS subprocess: localhost only, a domain of its own (10..101, unused at the time),
    the workspace's interface packages importable (:func:`with_interfaces`)."""
    env = with_interfaces(dict(os.environ))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain if domain is not None else free_domain())
    env["PYTHONUNBUFFERED"] = "1"
    return env


def small_table(n_tracks: int = 3, steps: int = 30, t0_ms: int = 100) -> TrackTable:
    """A few straight-line tracks at 10 Hz with distinct headings and speeds (starts staggered by 0.3 s)."""
    cols: dict[str, list] = {k: [] for k in ("track_id", "frame_id", "timestamp_ms", "x", "y", "vx", "vy", "psi_rad")}
    for k in range(n_tracks):
        psi = -2.5 + 1.7 * k
        speed = 3.0 + k
        for i in range(steps):
            t = t0_ms + 300 * k + 100 * i
            cols["track_id"].append(k + 1)
            cols["frame_id"].append(t // 100)
            cols["timestamp_ms"].append(t)
            cols["x"].append(1000.0 + 10 * k + speed * np.cos(psi) * i / 10)
            cols["y"].append(-50.0 + speed * np.sin(psi) * i / 10)
            cols["vx"].append(speed * np.cos(psi) + 0.2)  # a little side slip: lateral twist != 0
            cols["vy"].append(speed * np.sin(psi))
            cols["psi_rad"].append(psi)
    n = len(cols["track_id"])
    return TrackTable(agent_type=["car"] * n, length=np.full(n, 4.5), width=np.full(n, 1.8), **cols)


def run_cli(*args: str, timeout: float = 30, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run ``cpt-predictor ARGS`` to completion."""
    return subprocess.run(
        [*CLI, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env or ros_env()
    )


def start(argv: list[str], env: dict[str, str]) -> subprocess.Popen:
    """Start a process with piped text stdout/stderr."""
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)


def wait_for_line(proc: subprocess.Popen, marker: str, timeout: float = 15) -> None:
    """Block until ``proc`` prints a stdout line containing ``marker`` (fails on exit or timeout)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if marker in line:
            return
        if not line and proc.poll() is not None:
            raise AssertionError(f"process exited ({proc.returncode}) before {marker!r}: {proc.stderr.read()}")
    raise AssertionError(f"no {marker!r} from process within {timeout} s")


def stop(proc: subprocess.Popen, timeout: float = 10) -> tuple[str, str]:
    """Wait for ``proc`` to end (killing it if it overstays); returns (stdout, stderr)."""
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"{proc.args[1:4]} did not end within {timeout} s; stderr: {err}") from None


#: A subscriber process: ``probe.py OUT.json TYPE EXPECTED TIMEOUT CLOCK_TOPIC TOPIC...``.  Subscribes
#: to the clock topic and the topics (raw, deserialized with rclpy), prints "ready", spins until EXPECTED data
#: messages or TIMEOUT seconds, then writes {"messages": [[topic, wall_s, stamp_ns], ...],
#: "clock": [[wall_s, clock_ns], ...]} to OUT.json.
PROBE = r'''
import faulthandler, json, sys, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from cpt_predictor.ros.message_types import message_class

out, msgtype, expected, timeout = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
clock_topic, topics = sys.argv[5], sys.argv[6:]
cls = message_class(msgtype)
rclpy.init()
try:
    node = rclpy.create_node("probe")
    messages, clock = [], []
    def on_clock(m):
        clock.append((time.monotonic(), m.clock.sec * 10**9 + m.clock.nanosec))
    node.create_subscription(Clock, clock_topic, on_clock, QoSProfile(depth=100))
    def make(topic):
        def cb(raw):
            m = deserialize_message(raw, cls)
            messages.append((topic, time.monotonic(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec))
        return cb
    for t in topics:
        node.create_subscription(cls, t, make(t), QoSProfile(depth=1000), raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("ready", flush=True)
    t0 = time.monotonic()
    while len(messages) < expected and time.monotonic() - t0 < timeout:
        ex.spin_once(timeout_sec=0.05)
    end = time.monotonic() + 0.2  # late /clock ticks
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    with open(out, "w") as f:
        json.dump({"messages": messages, "clock": clock}, f)
    # The output is written; what is left is DDS teardown, which takes seconds when other work loads the
    # cores (CI saw a 5 s budget run out inside rcl_node_fini). A shutdown that hangs beyond 30 s: show where.
    faulthandler.dump_traceback_later(30, exit=True)
    ex.remove_node(node)
    ex.shutdown()
    node.destroy_node()
finally:
    rclpy.try_shutdown()
'''


def unique_prefix() -> str:
    """A topic prefix no other process uses: tests remap their topics (and /clock) under it, so a
    stray ROS process on the same domain (other helpers run ROS too) cannot feed them messages."""
    return f"/cpt_test_{uuid.uuid4().hex[:10]}"


def start_probe(
    tmp: Path, env: dict[str, str], msgtype: str, expected: int, timeout: float, topics: list[str], clock: str
):
    """Start :data:`PROBE`, wait until it is subscribed; returns (process, path of its JSON output)."""
    script = tmp / "probe.py"
    script.write_text(PROBE)
    out = tmp / "probe.json"
    argv = [sys.executable, str(script), str(out), msgtype, str(expected), str(timeout), clock, *topics]
    proc = start(argv, env)
    wait_for_line(proc, "ready")
    return proc, out
