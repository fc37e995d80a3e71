"""Message classes by type name (``pkg/msg/Name``), for tools that only know a bag's type strings."""

from __future__ import annotations

import importlib
import re

from cpt_predictor.ros.custom_types import PACKAGES

_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$")


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``msgtype`` (``nav_msgs/msg/Odometry``; ``nav_msgs/Odometry`` also accepted).

    Uses ``rosidl_runtime_py.utilities.get_message`` semantics without needing that package:
    imports ``<pkg>.msg`` and takes the class.  LookupError naming the type if it is not installed.
    """
    m = _TYPE_NAME.match(msgtype)
    if not m:
        raise LookupError(f"not a ROS 2 message type name (expected pkg/msg/Name): {msgtype!r}")
    pkg, kind, name = m.group(1), m.group(2) or "msg", m.group(3)
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
        cls = getattr(module, name)
    except (ImportError, AttributeError) as exc:
        hint = ""
        if pkg in PACKAGES:  # built in this workspace
            hint = "; scripts/bootstrap.sh builds it, `source scripts/ros_env.sh` puts it on the paths"
        raise LookupError(f"message type {msgtype!r} is not installed ({exc}){hint}") from None
    if not hasattr(cls, "_TYPE_SUPPORT") and not hasattr(type(cls), "__import_type_support__"):
        raise LookupError(f"{msgtype!r} resolved to {cls!r}, which is not a ROS message class")
    return cls
