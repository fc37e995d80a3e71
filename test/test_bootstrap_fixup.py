"""scripts/fix_rosidl_py_exports.py: the bootstrap's rewrite of the wheels' rosidl Python export files."""

import importlib.util
import sysconfig
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fix_rosidl_py_exports", ROOT / "scripts" / "fix_rosidl_py_exports.py")
fixup = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fixup)

BAD_PY = "/opt/python/cp311-cp311/include/python3.11"
BAD_NP = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"
# As the registry's std_msgs wheel ships it (share/std_msgs/cmake/...pyExport.cmake, line 60-63).
EXPORT = f"""# Create imported target std_msgs::std_msgs__rosidl_generator_py
add_library(std_msgs::std_msgs__rosidl_generator_py SHARED IMPORTED)

set_target_properties(std_msgs::std_msgs__rosidl_generator_py PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "{BAD_PY};{BAD_NP}"
  INTERFACE_LINK_LIBRARIES "std_msgs::std_msgs__rosidl_generator_c;/opt/python/cp311-cp311/lib/libfoo.so"
)
"""


def _prefix(tmp_path: Path, text: str, pkg: str = "std_msgs") -> Path:
    f = tmp_path / "share" / pkg / "cmake" / f"export_{pkg}__rosidl_generator_pyExport.cmake"
    f.parent.mkdir(parents=True)
    f.write_text(text)
    return f


def test_rewrites_the_builders_include_dirs_to_the_local_ones(tmp_path):
    f = _prefix(tmp_path, EXPORT)
    assert fixup.fix_prefix(tmp_path) == [f]
    text = f.read_text()
    local = f'INTERFACE_INCLUDE_DIRECTORIES "{sysconfig.get_paths()["include"]};{np.get_include()}"'
    assert local in text
    assert BAD_PY not in text and BAD_NP not in text
    # only the include directories: every other line is as it was
    assert [a for a in EXPORT.splitlines() if "INCLUDE_DIRECTORIES" not in a] == \
           [b for b in text.splitlines() if "INCLUDE_DIRECTORIES" not in b]


def test_idempotent_and_leaves_good_files_alone(tmp_path):
    f = _prefix(tmp_path, EXPORT)
    other = _prefix(tmp_path, 'INTERFACE_INCLUDE_DIRECTORIES "/usr/include"\n', pkg="good_msgs")
    assert fixup.fix_prefix(tmp_path) == [f]
    fixed = f.read_text()
    before = other.stat().st_mtime_ns
    assert fixup.fix_prefix(tmp_path) == []
    assert f.read_text() == fixed
    assert other.read_text() == 'INTERFACE_INCLUDE_DIRECTORIES "/usr/include"\n'
    assert other.stat().st_mtime_ns == before


def test_a_builder_path_that_exists_here_is_kept(tmp_path, monkeypatch):
    monkeypatch.setattr(fixup.os.path, "isdir", lambda p: p == BAD_PY)
    out = fixup.fix_text(EXPORT, "/py", "/np")
    assert f'"{BAD_PY};/np"' in out


def test_unknown_builder_paths_are_kept():
    text = 'INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/other;/a"\n'
    assert fixup.fix_text(text, "/py", "/np") == text


def test_command_line(tmp_path, capsys):
    _prefix(tmp_path, EXPORT)
    assert fixup.main([str(tmp_path)]) == 0
    assert "rewrote 1 of 1 export files" in capsys.readouterr().out
    assert fixup.main([]) == 2


def test_the_venvs_exports_are_fixed():
    """After scripts/bootstrap.sh no export file of the venv names a missing builder-side directory."""
    import sys

    files = fixup.export_files(sys.prefix)
    if not files:
        import pytest

        pytest.skip(f"no rosidl export files under {sys.prefix}/share")
    py, npy = fixup.local_include_dirs()
    assert all(fixup.fix_text(f.read_text(), py, npy) == f.read_text() for f in files)
