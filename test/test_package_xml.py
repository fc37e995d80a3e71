"""package.xml declares exactly what the code imports (rosdep installs from it; colcon orders builds by it).

The top-level imports of ``cpt_predictor/`` (every ``import`` and ``from ... import`` in every module, read
with :mod:`ast`, including those inside functions) are mapped to rosdep keys:

* the standard library (``sys.stdlib_module_names``) and ``cpt_predictor`` itself need no key;
* third-party Python modules by :data:`PYTHON_KEYS` (rosdep's ``python3-*`` keys);
* everything else is a ROS package, whose key is its own name (``rclpy``, ``std_msgs``, ``lanelet2``, and the
  packages of this repository, ``msgs/*/package.xml`` and ``third_party/*/package.xml``);
* :data:`OPTIONAL` modules are optional extras of setup.py (imported inside functions only): no key.

Every key must be a ``<depend>`` or ``<exec_depend>``, and every such declaration must be imported.  The
test-only imports of ``test/`` (those not declared for the package) must be ``<test_depend>``s, and every
``<test_depend>`` imported by a test.
"""

import ast
import sys
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "cpt_predictor"

#: Python module -> rosdep key (ROS packages are their own key and need no entry).
PYTHON_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "casadi": "python3-casadi-pip",
    "numba": "python3-numba",
    "rosbags": "python3-rosbags-pip",
    "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis",
    "jsonschema": "python3-jsonschema",
}

#: Optional extras (setup.py ``extras_require`` / requirements.txt), imported only where they are used.
OPTIONAL = {
    "torch": "the LSTM baseline of `evaluate` (cpt_predictor/evaluation/lstm.py)",
    "distributed": "`train --scheduler` (the optional extra 'distributed')",
    "dask": "the optional extra 'distributed' (its test)",
}

#: Where this repository keeps packages of its own beside cpt_predictor (message packages, vendored ones).
WORKSPACE_DIRS = ("msgs", "third_party")


def imports_of(directory: Path) -> dict[str, set[str]]:
    """Top-level module name -> the files (relative to the repository) that import it."""
    found: dict[str, set[str]] = defaultdict(set)
    for path in sorted(directory.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                found[name.split(".")[0]].add(str(path.relative_to(ROOT)))
    return found


def local_modules(directory: Path) -> set[str]:
    """Modules a test imports from its own directory (``node_support``, ``test_node_bad_input``, ...)."""
    return {p.stem for p in directory.glob("*.py")}


def workspace_packages() -> dict[str, str]:
    """Package name -> its package.xml (relative path) for the packages under :data:`WORKSPACE_DIRS`."""
    out = {}
    for d in WORKSPACE_DIRS:
        for xml in sorted((ROOT / d).rglob("package.xml")) if (ROOT / d).is_dir() else []:
            name = ET.parse(xml).getroot().findtext("name")
            if name:
                out[name.strip()] = str(xml.relative_to(ROOT))
    return out


def declared(*tags: str) -> set[str]:
    root = ET.parse(ROOT / "package.xml").getroot()
    return {(e.text or "").strip() for tag in tags for e in root.findall(tag)}


def required_keys(found: dict[str, set[str]], own: set[str]) -> dict[str, set[str]]:
    """rosdep key -> the files whose imports need it."""
    keys: dict[str, set[str]] = defaultdict(set)
    for module, files in found.items():
        if module in sys.stdlib_module_names or module in own or module in OPTIONAL:
            continue
        keys[PYTHON_KEYS.get(module, module)] |= files
    return keys


def _where(files: set[str]) -> str:
    shown = sorted(files)
    return ", ".join(shown[:3]) + (f" and {len(shown) - 3} more" if len(shown) > 3 else "")


def _missing_message(keys: dict[str, set[str]], have: set[str], tag: str, workspace: dict[str, str]) -> list[str]:
    out = []
    for key in sorted(set(keys) - have):
        why = f" (a package of this repository: {workspace[key]})" if key in workspace else ""
        out.append(f"<{tag}>{key}</{tag}> is missing{why}: imported by {_where(keys[key])}")
    return out


def launch_file_needs() -> dict[str, set[str]]:
    """What the shipped launch files need: the imports of ``launch/*.launch.py``, and for the XML files the
    XML front end (``launch_xml``) and, for a ``<node>``, ``launch_ros``."""
    found = imports_of(ROOT / "launch")
    for xml in sorted((ROOT / "launch").glob("*.launch.xml")):
        name = str(xml.relative_to(ROOT))
        found["launch_xml"].add(name)
        if ET.parse(xml).getroot().find(".//node") is not None:
            found["launch_ros"].add(name)
    return found


def test_exec_dependencies_are_exactly_the_imports_of_the_package():
    found = imports_of(ROOT / PACKAGE)
    for module, files in launch_file_needs().items():
        found[module] |= files
    keys = required_keys(found, {PACKAGE})
    have = declared("depend", "exec_depend")
    problems = _missing_message(keys, have, "exec_depend", workspace_packages())
    problems += [f"<exec_depend>{key}</exec_depend> is declared but {PACKAGE}/ never imports it"
                 for key in sorted(have - set(keys))]
    assert not problems, "package.xml and the imports of cpt_predictor/ disagree:\n" + "\n".join(problems)


def test_test_dependencies_are_the_test_only_imports():
    keys = required_keys(imports_of(ROOT / "test"), {PACKAGE} | local_modules(ROOT / "test"))
    runtime = declared("depend", "exec_depend")
    test_only = {k: files for k, files in keys.items() if k not in runtime}
    have = declared("test_depend")
    problems = _missing_message(test_only, have, "test_depend", workspace_packages())
    problems += [f"<test_depend>{key}</test_depend> is declared but no test imports it"
                 for key in sorted(have - set(test_only))]
    assert not problems, "package.xml and the imports of test/ disagree:\n" + "\n".join(problems)


def test_the_mapping_sees_imports_inside_functions_and_workspace_packages(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "m.py").write_text(
        "import os\nimport numpy as np\nfrom yaml import safe_load\nfrom . import sibling\n"
        "def f():\n    from cpt_predictor_msgs.msg import PairPrediction\n    import torch\n"
        "    from rclpy.node import Node\n"
    )
    msgs = tmp_path / "msgs" / "cpt_predictor_msgs"
    msgs.mkdir(parents=True)
    (msgs / "package.xml").write_text('<package format="3"><name>cpt_predictor_msgs</name></package>')
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    keys = required_keys(imports_of(pkg), {"pkg"})
    assert set(keys) == {"python3-numpy", "python3-yaml", "cpt_predictor_msgs", "rclpy"}
    assert workspace_packages() == {"cpt_predictor_msgs": "msgs/cpt_predictor_msgs/package.xml"}
    message = _missing_message(keys, {"rclpy", "python3-numpy", "python3-yaml"}, "exec_depend", workspace_packages())
    assert message == ["<exec_depend>cpt_predictor_msgs</exec_depend> is missing (a package of this repository: "
                       "msgs/cpt_predictor_msgs/package.xml): imported by pkg/m.py"]
