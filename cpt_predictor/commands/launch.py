"""launch: start a launch file with ROS 2's launch library, as ``ros2 launch cpt_predictor FILE name:=value`` does.

For a venv without the ``ros2`` command line (``ros2 launch`` needs ``ros2cli``, not on the package
registry): the vendored ``launch`` / ``launch_ros`` (``third_party/``, installed by
``scripts/bootstrap.sh``) run the file exactly as ``ros2 launch`` would (ros2launch's
``launch_a_launch_file``: one ``LaunchService``, the file included with the ``name:=value``
arguments).  ``FILE`` is a path, or the name of a file in the package's ``launch/`` directory
(``$(find-pkg-share cpt_predictor)/launch``, else the source tree's), e.g.
``cpt-predictor launch cpt_predictor.launch.xml map_file:=MAP.osm``.  The exit status is the
launch service's (non-zero when a process or the file failed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

PACKAGE = "cpt_predictor"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``launch``."""
    parser.add_argument("file", help="launch file: a path, or a file name in the package's launch/ directory")
    parser.add_argument("arguments", nargs="*", metavar="name:=value", help="launch arguments")
    parser.add_argument("--show-args", action="store_true", help="list the file's arguments and exit")


def launch_file(name: str) -> Path:
    """The launch file ``name``: as given if it exists, else in the package's installed or source ``launch/``."""
    p = Path(name)
    if p.is_file():
        return p
    places = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            places.append(Path(get_package_share_directory(PACKAGE)) / "launch" / name)
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    places.append(Path(__file__).resolve().parents[2] / "launch" / name)
    for place in places:
        if place.is_file():
            return place
    raise FileNotFoundError(f"no launch file {name!r} (looked in: {', '.join(str(q) for q in [p, *places])})")


def parsed_arguments(arguments: list[str]) -> list[tuple[str, str]]:
    """``name:=value`` strings as (name, value) pairs; ValueError naming a malformed one."""
    out = []
    for a in arguments:
        name, sep, value = a.partition(":=")
        if not sep or not name:
            raise ValueError(f"launch argument {a!r} is not of the form name:=value")
        out.append((name, value))
    return out


def run(args: argparse.Namespace) -> int:
    """Run the launch file (or list its arguments)."""
    try:
        from launch.launch_description_sources import AnyLaunchDescriptionSource

        import launch
    except ImportError as exc:
        raise RuntimeError(f"the launch library is not installed ({exc}); run scripts/bootstrap.sh") from exc

    path = launch_file(args.file)
    pairs = parsed_arguments(args.arguments)
    source = AnyLaunchDescriptionSource(str(path))
    if args.show_args:
        for arg in source.try_get_launch_description_without_context().get_launch_arguments():
            default = "" if arg.default_value is None else " (default: " + "".join(
                s.describe() for s in arg.default_value) + ")"
            print(f"    '{arg.name}':\n        {arg.description}{default}")
        return 0
    service = launch.LaunchService(argv=[f"{k}:={v}" for k, v in pairs])
    service.include_launch_description(launch.LaunchDescription([
        launch.actions.IncludeLaunchDescription(source, launch_arguments=pairs)]))
    return int(service.run())
