"""The ROS side of ``cpt-predictor demo``: node and replay processes, and an in-process subscriber.

A :class:`DemoSession` picks a ROS domain no other process on this machine uses (and on which no
other node is heard), sets ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` for
itself and its children, starts ``cpt_predictor_node`` and ``cpt-predictor replay`` as
subprocesses (their output in log files of the work directory) and subscribes to the node's
predictions and to ``/diagnostics``.  :meth:`DemoSession.close` ends every child it started.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from cpt_predictor.formats.prediction_document import PredictionDocumentError, parse_predictions_document
from cpt_predictor.formats.topics import remap_arguments
from cpt_predictor.formats.track_messages import NODE_NAME, PREDICTIONS_TOPIC

#: Domain ids the session picks from (the default port mapping allows 0..101; keep off 0).
DOMAINS = range(10, 102)


def stop_processes(procs: Iterable[subprocess.Popen], grace_s: float = 5.0) -> None:
    """SIGINT every running child (a clean rclpy shutdown), then SIGKILL any still there after ``grace_s``."""
    procs = list(procs)
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for proc in procs:
        try:
            proc.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def domains_in_use() -> set[int]:
    """DDS domains with a bound UDP port on this machine (RTPS: domain D uses ports 7400 + 250 D ...)."""
    used = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            port = int(line.split()[1].rsplit(":", 1)[1], 16)
            if port >= 7400:
                used.add((port - 7400) // 250)
    return used


def free_domain() -> int:
    """A random one of :data:`DOMAINS` that no process on this machine uses (any one if all are used)."""
    used = domains_in_use()
    return random.choice([d for d in DOMAINS if d not in used] or list(DOMAINS))


def follow_diagnostics(node: Node) -> dict[str, str]:
    """Subscribe ``node`` to ``/diagnostics``: the dict returned holds the predictor node's latest key-values.

    (Empty until its first diagnostics arrive; updated in place as ``node`` spins.)
    """
    diag: dict[str, str] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.hardware_id == NODE_NAME:
                diag.clear()
                diag.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, QoSProfile(depth=10))
    return diag


class SessionError(RuntimeError):
    """The demo could not run (a child died, nothing arrived in time); the message says what and where."""

    user_facing = True


class DemoSession:
    """Children and subscriber of one demo run (see the module docstring)."""

    def __init__(self, workdir: Path, domain: int | None = None,
                 on_document: Callable[[dict[str, Any]], None] | None = None) -> None:
        """Claim a domain (``domain`` if given, else a free one) and subscribe."""
        self.workdir = Path(workdir)
        self.on_document = on_document or (lambda doc: None)
        self.procs: dict[str, subprocess.Popen] = {}
        self.diag: dict[str, str] = {}
        self.diag_stamp = 0.0
        self.malformed = 0
        self.context: rclpy.Context | None = None
        candidates = [domain] if domain is not None else random.sample(
            [d for d in DOMAINS if d not in domains_in_use()] or list(DOMAINS), k=5)
        for d in candidates:
            self._open(d)
            self.spin(0.5)
            others = [n for n in self.node.get_node_names() if n != self.node.get_name()]
            if not others or domain is not None:
                break
            self._close_ros()
        else:
            raise SessionError("no ROS domain without other nodes found; pass --domain")
        self.domain = d

    def _open(self, domain: int) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(f"cpt_demo_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.node.create_subscription(String, PREDICTIONS_TOPIC, self._on_predictions,
                                      QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, QoSProfile(depth=10))

    def _on_predictions(self, msg: String) -> None:
        try:
            doc = parse_predictions_document(msg.data)
        except PredictionDocumentError:
            self.malformed += 1
            return
        self.on_document(doc)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.hardware_id == NODE_NAME:
                self.diag = {kv.key: kv.value for kv in st.values}
                self.diag_stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    # -- children -----------------------------------------------------------------------------

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        """Start a child (stdout and stderr to ``WORKDIR/<name>.log``) in this session's environment."""
        log = open(self.workdir / f"{name}.log", "w")  # the child holds it
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=self.workdir)
        log.close()
        self.procs[name] = proc
        return proc

    def log_tail(self, name: str, lines: int = 15) -> str:
        """The last lines of a child's log."""
        try:
            return "\n".join((self.workdir / f"{name}.log").read_text().splitlines()[-lines:])
        except OSError:
            return ""

    def start_node(self, map_file: Path, **params: Any) -> subprocess.Popen:
        """``cpt_predictor_node --ros-args -p map_file:=MAP -p k:=v ...``."""
        argv = [sys.executable, "-m", "cpt_predictor.ros.node", "--ros-args", *remap_arguments(),
                "-p", f"map_file:={map_file}"]
        for k, v in params.items():
            argv += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
        return self.start("node", argv)

    def start_replay(self, bag: Path, rate: float) -> subprocess.Popen:
        """``cpt-predictor replay BAG --rate R`` (waiting for the node's subscription)."""
        return self.start("replay", [sys.executable, "-m", "cpt_predictor.cli", "replay", str(bag), "--rate", str(rate),
                                     "--wait-subscribers", "20"])

    def check_alive(self, name: str) -> None:
        """SessionError with the child's log if it has exited."""
        proc = self.procs[name]
        if proc.poll() is not None:
            raise SessionError(f"{name} exited with status {proc.returncode}; its log "
                               f"({self.workdir / (name + '.log')}) ends:\n{self.log_tail(name)}")

    # -- spinning -----------------------------------------------------------------------------

    def spin(self, seconds: float) -> None:
        """Process callbacks for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(0.0, end - time.monotonic())))

    def spin_until(self, cond: Callable[[], bool], timeout: float, what: str, alive: tuple[str, ...] = ()) -> None:
        """Process callbacks until ``cond()``; SessionError after ``timeout`` s or when a child in ``alive`` dies."""
        deadline = time.monotonic() + timeout
        while not cond():
            for name in alive:
                self.check_alive(name)
            if time.monotonic() > deadline:
                raise SessionError(f"timed out after {timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def fresh_diagnostics(self, timeout: float = 5.0) -> dict[str, str]:
        """The node's first /diagnostics values published after this call (the node runs on wall time)."""
        t = time.time()
        self.spin_until(lambda: self.diag_stamp > t, timeout, "the node's diagnostics", ("node",))
        return dict(self.diag)

    # -- the end ------------------------------------------------------------------------------

    def _close_ros(self) -> None:
        if self.context is None:
            return
        try:
            self.executor.shutdown(timeout_sec=1)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
            self.context = None

    def close(self) -> None:
        """End the children (SIGINT, then SIGKILL after 5 s) and this process's rclpy."""
        stop_processes(self.procs.values())
        self._close_ros()
