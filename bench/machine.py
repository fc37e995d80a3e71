"""The machine a benchmark ran on: CPUs, CPU model, memory, load average, versions, commit, shipped models.

Shared by the ``bench/`` scripts (each prints it and stores it with its figures).
"""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _mem_total_gib() -> float:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return float("nan")


def _commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             timeout=10)
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return out.stdout.strip() + (" (work tree modified)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _models() -> dict[str, str]:
    """The shipped model files (``config/cpt_params*.yaml``) and the first 12 hex digits of their SHA-256."""
    import hashlib

    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()[:12] for p in sorted((REPO / "config").glob(
        "cpt_params*.yaml"))}


def machine_info() -> dict[str, object]:
    """CPUs, CPU model, memory, load average (1/5/15 min), Python and numpy versions, the commit, the time."""
    import numpy as np

    load = os.getloadavg()
    return {
        "nproc": len(os.sched_getaffinity(0)),
        "cpu_count": os.cpu_count(),
        "cpu_model": _cpu_model(),
        "memory_gib": round(_mem_total_gib(), 1),
        "load_average": [round(x, 2) for x in load],
        "python": platform.python_version(),
        "numpy": np.__version__,
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "unset"),
        "commit": _commit(),
        "models": _models(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def machine_line(info: dict[str, object] | None = None) -> str:
    """One line for a report."""
    m = info or machine_info()
    la = m["load_average"]
    return (f"{m['nproc']} CPUs ({m['cpu_model']}), {m['memory_gib']} GiB; load average {la[0]} {la[1]} {la[2]}; "
            f"Python {m['python']}, numpy {m['numpy']}; commit {m['commit']}; {m['date']}"
            + ("; models " + ", ".join(f"{k} {v}" for k, v in m["models"].items()) if m.get("models") else ""))


def load_line() -> str:
    """The current load average, for the end of a run."""
    la = os.getloadavg()
    return f"load average now {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}"
