"""The package builds with colcon as an ament_python package, and installs its data files."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).with_name("colcon")


def test_colcon_builds_ament_python_package(tmp_path: Path) -> None:
    src = tmp_path / "src"
    shutil.copytree(REPO, src / "bha_advisor", ignore=shutil.ignore_patterns(
        ".venv", ".git", "out", "build", "install", "log", "*.egg-info", "__pycache__", ".*_cache"))
    res = subprocess.run(
        [str(COLCON), "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(src),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install")],
        capture_output=True, text=True, timeout=300, check=False, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 package finished" in res.stdout
    inst = tmp_path / "install" / "bha_advisor"
    assert (inst / "lib" / "bha_advisor" / "bha-advisor").exists()
    assert (inst / "share" / "bha_advisor" / "package.xml").exists()
    assert (inst / "share" / "bha_advisor" / "config" / "well_guide_7_100.yaml").exists()
    assert (inst / "share" / "ament_index" / "resource_index" / "packages" / "bha_advisor").exists()
