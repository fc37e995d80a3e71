"""Point the ROS wheels' exported rosidl Python targets at this machine's Python and numpy headers.

Why: the registry's ``ros-*`` message wheels (std_msgs, geometry_msgs, ...) were built in a
manylinux container, and each one's ``share/<pkg>/cmake/export_<pkg>__rosidl_generator_pyExport.cmake``
records the include directories of *that* build's Python and numpy (one line in the file)::

    INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;
        /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"

CMake refuses to configure a package that links such a target when a listed directory does not
exist ("Imported target ... includes non-existent path"), so ``colcon build`` of any interface
package that depends on those messages fails here.  This rewrites exactly those two entries to
``sysconfig.get_paths()['include']`` and ``numpy.get_include()`` of the running interpreter (the
venv's), and only in a file where such a path is present and missing on this machine: a file
that is already right, or a build machine that really has ``/opt/python/...``, is left alone, so
running it again changes nothing.

Usage: ``python scripts/fix_rosidl_py_exports.py PREFIX`` (the venv) prints how many files it
rewrote.  No ROS import.
"""

from __future__ import annotations

import os
import re
import sys
import sysconfig
from pathlib import Path

#: The wheel builder's interpreter prefix (manylinux images keep CPython under /opt/python/cpXY-cpXY).
BUILDER_PREFIX = "/opt/python/"
_INCLUDE_DIRS = re.compile(r'(INTERFACE_INCLUDE_DIRECTORIES\s+")([^"]*)(")')
_PYTHON_INCLUDE = re.compile(r"^/opt/python/[^/]+/include/python3\.\d+$")
_NUMPY_INCLUDE = re.compile(r"^/opt/python/[^/]+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include$")


def local_include_dirs() -> tuple[str, str]:
    """(Python's C include directory, numpy's) of the running interpreter."""
    import numpy

    return sysconfig.get_paths()["include"], numpy.get_include()


def fix_text(text: str, python_include: str, numpy_include: str) -> str:
    """``text`` with every missing builder-side Python/numpy include directory replaced by the local one."""

    def entry(path: str) -> str:
        if not path.startswith(BUILDER_PREFIX) or os.path.isdir(path):
            return path
        if _PYTHON_INCLUDE.match(path):
            return python_include
        if _NUMPY_INCLUDE.match(path):
            return numpy_include
        return path

    def includes(m: re.Match[str]) -> str:
        return m.group(1) + ";".join(entry(p) for p in m.group(2).split(";")) + m.group(3)

    return _INCLUDE_DIRS.sub(includes, text)


def fix_file(path: str | Path, python_include: str, numpy_include: str) -> bool:
    """Rewrite ``path`` in place if it names a missing builder-side include directory; True if it did."""
    path = Path(path)
    text = path.read_text()
    if BUILDER_PREFIX not in text:
        return False
    fixed = fix_text(text, python_include, numpy_include)
    if fixed == text:
        return False
    path.write_text(fixed)
    return True


def export_files(prefix: str | Path) -> list[Path]:
    """Every ``*__rosidl_generator_pyExport.cmake`` under ``prefix/share``."""
    return sorted(Path(prefix, "share").glob("*/cmake/*__rosidl_generator_pyExport.cmake"))


def fix_prefix(prefix: str | Path) -> list[Path]:
    """Fix every export file of the install prefix ``prefix``; returns the files rewritten."""
    python_include, numpy_include = local_include_dirs()
    return [p for p in export_files(prefix) if fix_file(p, python_include, numpy_include)]


def main(argv: list[str]) -> int:
    """Command line: ``fix_rosidl_py_exports.py PREFIX``."""
    if len(argv) != 1:
        print("usage: fix_rosidl_py_exports.py PREFIX", file=sys.stderr)
        return 2
    fixed = fix_prefix(argv[0])
    print(f"fix_rosidl_py_exports: rewrote {len(fixed)} of {len(export_files(argv[0]))} export files under {argv[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
