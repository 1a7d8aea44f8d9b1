"""colcon builds both packages: the ament_python bha_advisor and the rosidl bha_advisor_msgs."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
COLCON = VENV_BIN / "colcon"


@pytest.mark.slow
def test_colcon_builds_both_packages(tmp_path: Path) -> None:
    src = tmp_path / "src" / "bha_advisor"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(
        ".venv", ".git", "out", "build", "install", "log", "*.egg-info", "__pycache__", ".*_cache"))
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix, PATH=f"{VENV_BIN}{os.pathsep}{os.environ['PATH']}")
    res = subprocess.run(
        [str(COLCON), "--log-base", str(tmp_path / "log"), "build",
         "--base-paths", str(src), str(src / "msg_defs"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
         "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"],
        capture_output=True, text=True, timeout=600, check=False, cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "2 packages finished" in res.stdout, res.stdout
    inst = tmp_path / "install"
    assert (inst / "bha_advisor" / "lib" / "bha_advisor" / "bha-advisor").exists()
    assert (inst / "bha_advisor" / "lib" / "bha_advisor" / "bha_advisor_node").exists()
    assert (inst / "bha_advisor" / "share" / "bha_advisor" / "config" / "advisor_params.yaml").exists()
    assert (inst / "bha_advisor_msgs" / "share" / "bha_advisor_msgs" / "msg" / "Advisory.msg").exists()
    generated = "lib/python3*/site-packages/bha_advisor_msgs/msg/_advisory.py"
    assert list((inst / "bha_advisor_msgs").glob(generated))


def _exec_depends() -> set[str]:
    from defusedxml import ElementTree

    root = ElementTree.parse(REPO / "package.xml").getroot()
    return {e.text.strip() for e in root.iter("exec_depend") if e.text}


def test_package_xml_declares_every_ros_package_the_code_imports() -> None:
    """Every ``pkg.msg`` (and rclpy) imported by the package is an exec_depend of package.xml."""
    imported: set[str] = set()
    for path in (REPO / "bha_advisor").rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.endswith(".msg"):
                imported.add(node.module.split(".")[0])
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                imported.update(n.split(".")[0] for n in names if n.split(".")[0] == "rclpy")
    # builtin_interfaces and std_msgs come in through the messages (Time, Header) the node uses
    required = imported | {"bha_advisor_msgs", "rcl_interfaces", "builtin_interfaces", "diagnostic_msgs",
                           "std_msgs"}
    missing = required - _exec_depends()
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"
    assert {"rclpy", "bha_advisor_msgs", "rcl_interfaces", "diagnostic_msgs"} <= imported


ROSDEP_KEYS = {"numpy": "python3-numpy", "yaml": "python3-yaml", "serial": "python3-serial"}


def test_package_xml_declares_the_rosdep_key_of_each_python_library_it_maps() -> None:
    """numpy, PyYAML and pyserial (the bridge's serial source) are imported and declared by rosdep key."""
    imported: set[str] = set()
    for path in (REPO / "bha_advisor").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                imported.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                imported.add(node.module.split(".")[0])
    assert set(ROSDEP_KEYS) <= imported  # each is really used (pyserial lazily, in ros/wits_bridge.py)
    missing = {ROSDEP_KEYS[m] for m in ROSDEP_KEYS} - _exec_depends()
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"


def test_every_module_says_what_it_is() -> None:
    """Each module of the package opens with a docstring whose first line is one sentence."""
    for path in sorted((REPO / "bha_advisor").rglob("*.py")):
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
        assert doc, f"{path.relative_to(REPO)} has no module docstring"
        first = doc.splitlines()[0]
        assert len(first) > 20 and not first.startswith(" "), f"{path.relative_to(REPO)}: {first!r}"
