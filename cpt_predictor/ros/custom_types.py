"""The workspace's own message types for rosbags: ``cpt_predictor_msgs`` and the vendored ``autoware_perception_msgs``.

rosbags writes, reads and describes messages (each connection's definition and RIHS01 type hash
in ``metadata.yaml``) from a typestore; its ``ROS2_JAZZY`` store knows the standard packages only.
:func:`typestore` is that store with these two packages added from their ``.msg`` text
(``rosbags.typesys.get_types_from_msg`` + ``Typestore.register``): the definitions in the
repository (``msgs/cpt_predictor_msgs/msg``, ``third_party/autoware_perception_msgs/msg``), or, where
cpt_predictor runs from an install space without the source tree, the ``share/<pkg>/msg`` files
that the built packages installed (found on ``AMENT_PREFIX_PATH``).  The type hashes it computes
are rosidl's (``test/test_interface_bags.py`` checks them against the build), so ``ros2 bag`` and
rclpy accept the bags.

Every bag tool takes its typestore from here.  The rclpy classes of the same types (for
publishing) come from the colcon build of ``scripts/bootstrap.sh``; ``scripts/ros_env.sh`` puts
it on the paths.  No rclpy import.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

#: The interface packages of this workspace, and their source directories in the repository.
PACKAGES = {
    "cpt_predictor_msgs": Path("msgs") / "cpt_predictor_msgs",
    "autoware_perception_msgs": Path("third_party") / "autoware_perception_msgs",
}
_REPO = Path(__file__).resolve().parents[2]


def msg_dir(package: str) -> Path:
    """The directory of ``package``'s ``.msg`` files: the repository's, else an installed ``share/<package>/msg``.

    LookupError naming the places looked at if neither exists.
    """
    if package not in PACKAGES:
        raise LookupError(f"{package!r} is not one of this workspace's interface packages {sorted(PACKAGES)}")
    candidates = [_REPO / PACKAGES[package] / "msg"]
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates += [Path(p) / "share" / package / "msg" for p in prefixes]
    for c in candidates:
        if c.is_dir() and any(c.glob("*.msg")):
            return c
    raise LookupError(f"no .msg files of {package} in {', '.join(str(c) for c in candidates)}")


@functools.cache
def custom_types() -> dict:
    """Every message of :data:`PACKAGES` as rosbags type definitions (``pkg/msg/Name`` -> fields), parsed once."""
    types: dict = {}
    for package in PACKAGES:
        for path in sorted(msg_dir(package).glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(encoding="utf-8"), f"{package}/msg/{path.stem}"))
    return types


def register_custom_types(store: Typestore) -> Typestore:
    """Add :func:`custom_types` to ``store`` (in place; a type it has already, with the same definition, is fine)."""
    store.register(custom_types())
    return store


def typestore() -> Typestore:
    """A new rosbags typestore: ROS 2 Jazzy's standard messages plus this workspace's (see the module docstring)."""
    return register_custom_types(get_typestore(Stores.ROS2_JAZZY))
