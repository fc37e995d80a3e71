"""Lint as a test (ROS packages run flake8 as a test; this project uses ruff)."""

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_clean():
    ruff = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    assert ruff, "ruff is not installed (scripts/bootstrap.sh installs it)"
    result = subprocess.run([ruff, "check", "--no-cache", str(ROOT)], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr


def test_no_module_imports_another_modules_private_names():
    """A name with a leading underscore is its module's own: the package imports only public names."""
    found = []
    for path in sorted((ROOT / "cpt_predictor").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.Import):
                names = [part for a in node.names for part in a.name.split(".")]
            else:
                continue
            found += [f"{path.relative_to(ROOT)}:{node.lineno}: {n}" for n in names
                      if n.startswith("_") and not n.startswith("__")]
    assert not found, "\n".join(found)


def test_the_pre_commit_hook_runs_the_pinned_ruff():
    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    pin = re.search(r"^ruff==(\S+)$", (ROOT / "requirements.txt").read_text(), re.M)
    assert pin, "requirements.txt pins no ruff"
    repos = [r for r in config["repos"] if r["repo"].endswith("/ruff-pre-commit")]
    assert len(repos) == 1 and repos[0]["rev"] == f"v{pin.group(1)}", (repos, pin.group(1))
    assert [h["id"] for h in repos[0]["hooks"]] == ["ruff-check"]
