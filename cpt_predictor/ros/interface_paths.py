"""Where the workspace's interface packages are installed, and a process environment that finds them.

``scripts/bootstrap.sh`` builds ``cpt_predictor_msgs`` and ``autoware_perception_msgs`` into one merged
colcon install space in the venv (:data:`INTERFACES`); ``scripts/ros_env.sh`` puts it on the paths of a
shell.  :func:`with_interfaces` does the same for a process started from Python (the tests' ROS
subprocesses, the benchmarks), without a shell.  Their shared libraries are found through
``LD_LIBRARY_PATH``, which the dynamic loader reads when a process starts: a process must be started
with it (setting it in ``os.environ`` afterwards does not help the process itself).  No rclpy import.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

#: Where scripts/bootstrap.sh installs the workspace's interface packages (cpt_predictor_msgs,
#: autoware_perception_msgs; one merged colcon install space in the venv).
INTERFACES = Path(sys.prefix) / "ros_interfaces" / "install"


def _prepend(env: dict[str, str], key: str, path: str) -> None:
    parts = [p for p in env.get(key, "").split(os.pathsep) if p]
    if path not in parts:
        env[key] = os.pathsep.join([path, *parts])


def with_interfaces(env: dict[str, str]) -> dict[str, str]:
    """``env`` with the interface packages on the paths, as scripts/ros_env.sh sets them (a no-op if not built)."""
    if (INTERFACES / "lib").is_dir():
        site = sorted(INTERFACES.glob("lib/python3*/site-packages"))
        if site:
            _prepend(env, "PYTHONPATH", str(site[0]))
        _prepend(env, "LD_LIBRARY_PATH", str(INTERFACES / "lib"))
        env.setdefault("AMENT_PREFIX_PATH", sys.prefix)  # the venv is ROS's prefix
        _prepend(env, "AMENT_PREFIX_PATH", str(INTERFACES))
    return env
