"""The ament_python package: metadata, colcon build layout, and the installed entry points."""

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def test_package_xml_format3_declares_runtime_dependencies():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "cpt_predictor"
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.findall("exec_depend")}
    for needed in ("rclpy", "std_msgs", "geometry_msgs", "nav_msgs", "visualization_msgs", "diagnostic_msgs",
                   "rosgraph_msgs", "lanelet2", "python3-numpy", "python3-scipy", "python3-yaml"):
        assert needed in deps, needed
    assert any("casadi" in d for d in deps) and any("rosbags" in d for d in deps)


def test_resource_marker_and_setup_cfg():
    assert (ROOT / "resource" / "cpt_predictor").is_file()
    cfg = (ROOT / "setup.cfg").read_text()
    assert "script_dir=$base/lib/cpt_predictor" in cfg and "install_scripts=$base/lib/cpt_predictor" in cfg


def test_cli_help_lists_subcommands():
    out = subprocess.run([str(BIN / "cpt-predictor"), "--help"], capture_output=True, text=True, check=True).stdout
    assert "check-model" in out


def test_cli_check_model_reports_bad_file_without_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    doc = yaml.safe_load((ROOT / "config" / "cpt_params.yaml").read_text())
    doc["cpt"]["alpha"] = 3
    bad.write_text(yaml.safe_dump(doc))
    res = subprocess.run([str(BIN / "cpt-predictor"), "check-model", str(bad)], capture_output=True, text=True)
    assert res.returncode == 1
    assert "cpt.alpha = 3.0 is outside its allowed range (0, 1]" in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.timeout(240)
def test_colcon_build_installs_like_ros_expects(tmp_path):
    colcon = BIN / "colcon"
    if not colcon.exists():
        pytest.skip("colcon is not installed in this environment (scripts/bootstrap.sh installs it)")
    ws = tmp_path / "ws"
    (ws / "src").mkdir(parents=True)
    src = ws / "src" / "cpt_predictor"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "out",
                                                              "__pycache__", "*.egg-info", ".*cache", ".hypothesis"))
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}")
    res = subprocess.run([str(colcon), "build", "--packages-select", "cpt_predictor"], cwd=ws, env=env,
                         capture_output=True, text=True, timeout=230)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    install = ws / "install" / "cpt_predictor"
    share = install / "share" / "cpt_predictor"
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "cpt_predictor").is_file()
    assert (share / "package.xml").is_file()
    assert (share / "config" / "cpt_params.yaml").is_file()
    # Autoware's layout: the launch files, the node's parameter file and its schema
    for rel in ("launch/cpt_predictor.launch.xml", "launch/cpt_predictor.launch.py",
                "config/cpt_predictor.param.yaml", "schema/cpt_predictor.schema.json"):
        assert (share / rel).is_file(), rel
    exe = install / "lib" / "cpt_predictor" / "cpt-predictor"
    assert exe.is_file() and os.access(exe, os.X_OK)
    # What `ros2 run cpt_predictor cpt-predictor` would start must run from the install space alone.
    site = next(install.glob("lib/python3*/site-packages"))
    run_env = dict(env, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(install))
    out = subprocess.run([sys.executable, str(exe), "check-model"], env=run_env, capture_output=True, text=True,
                         cwd=tmp_path, timeout=60)
    assert out.returncode == 0, out.stderr
    assert str(share / "config" / "cpt_params.yaml") in out.stdout
