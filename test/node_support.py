"""Shared helpers of the test_node_* tests: the node in a subprocess, an in-process rclpy probe.

The probe is a node of its own in the test process, on the test's ROS domain (its own
``rclpy.Context``): it waits on the graph, reads ``/diagnostics``, publishes bad input and calls
the node's parameter service.  Every process any test starts gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST`` and the test's domain (see :func:`ros_tools_support.ros_env`).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ros_tools_support import CLI, ROOT, free_domain, ros_env

from cpt_predictor.formats.topics import remap_arguments
from cpt_predictor.ros.demo_session import stop_processes

BIN = Path(sys.executable).parent
NODE_EXE = [str(BIN / "cpt_predictor_node")] if (BIN / "cpt_predictor_node").exists() else [
    sys.executable, "-m", "cpt_predictor.ros.node"]
CLI_EXE = [str(BIN / "cpt-predictor")] if (BIN / "cpt-predictor").exists() else CLI
NODE = "/cpt_predictor"
PREDICTIONS = f"{NODE}/predictions"


class Processes:
    """Child processes of one test, their output in files; :meth:`kill_all` in a ``finally``."""

    def __init__(self, tmp: Path, env: dict[str, str]) -> None:
        self.tmp, self.env = tmp, env
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        out = open(self.tmp / f"{name}.out", "w")  # closed with the process
        err = open(self.tmp / f"{name}.err", "w")
        proc = subprocess.Popen(argv, stdout=out, stderr=err, text=True, cwd=ROOT, env=self.env)
        out.close()
        err.close()
        self.procs[name] = proc
        return proc

    def output(self, name: str) -> tuple[str, str]:
        return (self.tmp / f"{name}.out").read_text(), (self.tmp / f"{name}.err").read_text()

    def wait(self, name: str, timeout: float) -> int:
        try:
            return self.procs[name].wait(timeout)
        except subprocess.TimeoutExpired:
            out, err = self.output(name)
            raise AssertionError(f"{name} did not end within {timeout} s; stderr:\n{err[-3000:]}") from None

    def alive(self, name: str) -> None:
        if self.procs[name].poll() is not None:
            raise AssertionError(f"{name} exited ({self.procs[name].returncode}): {self.output(name)[1][-3000:]}")

    def kill_all(self) -> None:
        """SIGINT first (a clean rclpy shutdown), then SIGKILL for any child that lingers."""
        stop_processes(self.procs.values())


#: The tests' node never skips a frame for lagging (max_frame_lag_ms): they compare every frame with
#: ``predict``, and replay at several times real time on machines busy with other work; the overload rule
#: itself is tested apart (test_frame_skipping.py).
NO_SKIPPING_MS = 3_600_000


def node_argv(map_file: str | Path, remaps: dict[str, str] | None = None, **params: Any) -> list[str]:
    """``cpt_predictor_node --ros-args -r ~/...:=... -p map_file:=... -p k:=v ...``.

    Every private topic remapped to the launch files' default (``remaps``: others, by private name);
    ``max_frame_lag_ms`` :data:`NO_SKIPPING_MS` unless given.
    """
    params = {"max_frame_lag_ms": NO_SKIPPING_MS, **params}
    argv = [*NODE_EXE, "--ros-args", *remap_arguments(remaps), "-p", f"map_file:={map_file}"]
    for k, v in params.items():
        argv += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return argv


class Probe:
    """An in-process rclpy node on ``domain`` (own context): graph waits, /diagnostics, publishers, services."""

    def __init__(self, domain: int, name: str = "test_probe") -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # read by rclpy.init
        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(f"{name}_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        #: The latest /diagnostics values of the node (key -> string), and how many arrays came.
        self.diag: dict[str, str] = {}
        self.diag_count = 0
        self.diag_max: dict[str, float] = {}  # largest value of each numeric key so far
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, QoSProfile(depth=10))
        self.docs: list[dict[str, Any]] = []

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            if st.hardware_id == "cpt_predictor":
                self.diag = {kv.key: kv.value for kv in st.values}
                self.diag_count += 1
                for k, v in self.diag.items():
                    try:
                        self.diag_max[k] = max(self.diag_max.get(k, -math.inf), float(v))
                    except ValueError:
                        pass

    def subscribe_predictions(self) -> None:
        """Collect the node's documents (parsed) into :attr:`docs`."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.node.create_subscription(
            String, PREDICTIONS, lambda m: self.docs.append(json.loads(m.data)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(0.0, end - time.monotonic())))

    def spin_until(self, cond: Callable[[], bool], timeout: float, what: str,
                   alive: Callable[[], None] | None = None) -> None:
        """Spin until ``cond()`` (AssertionError naming ``what`` after ``timeout`` s; ``alive`` checks children)."""
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}; diagnostics {self.diag}")
            if alive is not None:
                alive()
            self.executor.spin_once(timeout_sec=0.02)

    def diag_int(self, key: str) -> int:
        return int(self.diag.get(key, 0))

    def fresh_diagnostics(self, timeout: float = 15.0) -> dict[str, str]:
        """/diagnostics values published after this call: the second to arrive after it.

        (Not by header stamp: that is the node's clock, which is the replay's /clock with use_sim_time.)
        """
        n = self.diag_count
        self.spin_until(lambda: self.diag_count >= n + 2, timeout, "fresh diagnostics")
        return dict(self.diag)

    def wait_process(self, proc: subprocess.Popen, timeout: float, name: str = "process") -> int:
        """Spin (keeping the diagnostics current) until ``proc`` ends; its exit status."""
        self.spin_until(lambda: proc.poll() is not None, timeout, f"{name} to end")
        return proc.returncode

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1)
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown(context=self.context)


def domain_env() -> tuple[int, dict[str, str]]:
    """A free domain id and the environment for processes on it."""
    domain = free_domain()
    return domain, ros_env(domain)


def claim_domain(attempts: int = 5, listen_s: float = 0.6) -> tuple[Probe, dict[str, str]]:
    """A probe on a domain no other ROS node is seen on, and the environment for processes on it.

    Other helpers run ROS tests at the same time: a domain that looked free (no bound port) may be
    taken a moment later.  The probe binds the domain's ports first (so others' checks see it in use),
    then listens for foreign nodes and moves on to another domain if it hears any.
    """
    for _ in range(attempts):
        domain = free_domain()
        probe = Probe(domain)
        probe.spin(listen_s)
        others = [n for n in probe.node.get_node_names() if n != probe.node.get_name()]
        if not others:
            return probe, ros_env(domain)
        probe.close()
    raise AssertionError(f"no ROS domain without foreign nodes after {attempts} attempts")


def run_cli(*args: str, env: dict[str, str], timeout: float = 60) -> str:
    """``cpt-predictor ARGS`` to completion; its stdout (AssertionError with stderr if it fails)."""
    p = subprocess.run([*CLI_EXE, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT, env=env)
    assert p.returncode == 0, f"cpt-predictor {' '.join(args)} failed: {p.stderr[-3000:]}"
    return p.stdout
