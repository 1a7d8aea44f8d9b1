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
    assert (inst / "bha_advisor" / "lib" / "bha_advisor" / "bha_advisor_lifecycle_node").exists()
    assert (inst / "bha_advisor" / "share" / "bha_advisor" / "launch" / "advisor.launch.py").exists()
    assert (inst / "bha_advisor" / "share" / "bha_advisor" / "config" / "advisor_params.yaml").exists()
    assert (inst / "bha_advisor_msgs" / "share" / "bha_advisor_msgs" / "msg" / "Advisory.msg").exists()
    generated = "lib/python3*/site-packages/bha_advisor_msgs/msg/_advisory.py"
    assert list((inst / "bha_advisor_msgs").glob(generated))


def _exec_depends() -> set[str]:
    from defusedxml import ElementTree

    root = ElementTree.parse(REPO / "package.xml").getroot()
    return {e.text.strip() for e in root.iter("exec_depend") if e.text}


def _top_level_imports(paths: list[Path]) -> dict[str, set[str]]:
    """Top-level module of every absolute import -> the files importing it."""
    found: dict[str, set[str]] = {}
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.module and not node.level
                     else [])
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(str(path.relative_to(REPO)))
    return found


PACKAGE_IMPORTS = _top_level_imports(sorted((REPO / "bha_advisor").rglob("*.py")))
LAUNCH_IMPORTS = _top_level_imports(sorted((REPO / "launch").glob("*.py")))
# Installed ROS packages: the ament index of this prefix (the ROS 2 wheels and our messages).
ROS_INDEX = Path(sys.prefix) / "share" / "ament_index" / "resource_index" / "packages"
# The Python libraries the package imports -> their rosdep key (rosdistro rosdep/python.yaml),
# or None where rosdistro has no key: pip installs those from setup.py.
PYTHON_LIBRARIES: dict[str, str | None] = {
    "numpy": "python3-numpy", "yaml": "python3-yaml", "matplotlib": "python3-matplotlib",
    "defusedxml": "python3-defusedxml", "serial": "python3-serial",
    "mcap": None, "mcap_ros2": None, "lz4": None, "zstandard": None, "rerun": None, "lasio": None,
    "dask": None, "asyncua": None,
}
# exec_depends needed at run time but not imported by name: (package, why).
NOT_IMPORTED = {"std_msgs": "the Header of every bha_advisor_msgs message"}


def _ros_packages() -> set[str]:
    assert ROS_INDEX.is_dir(), ROS_INDEX
    return {p.name for p in ROS_INDEX.iterdir()}


def _classify() -> tuple[set[str], set[str], set[str]]:
    """(ROS packages, Python libraries, unclassified) among the package's imports."""
    ros, libraries, unknown = set(), set(), set()
    installed_ros = _ros_packages()
    for name in PACKAGE_IMPORTS:
        if name in sys.stdlib_module_names or name == "bha_advisor":
            continue
        if name in installed_ros:
            ros.add(name)
        elif name in PYTHON_LIBRARIES:
            libraries.add(name)
        else:
            unknown.add(name)
    return ros, libraries, unknown


def test_every_import_is_the_standard_library_a_ros_package_or_a_known_library() -> None:
    _, _, unknown = _classify()
    assert not unknown, {n: sorted(PACKAGE_IMPORTS[n]) for n in unknown}  # add it to PYTHON_LIBRARIES


def test_package_xml_declares_every_ros_package_the_code_and_the_launch_files_import() -> None:
    ros, _, _ = _classify()
    assert {"rclpy", "bha_advisor_msgs", "rcl_interfaces", "diagnostic_msgs", "std_srvs"} <= ros
    launch = {n for n in LAUNCH_IMPORTS if n not in sys.stdlib_module_names}
    assert {"launch", "launch_ros", "ament_index_python", "lifecycle_msgs"} <= launch
    missing = (ros | launch) - _exec_depends()
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}: imported by " + \
        str({n: sorted({*PACKAGE_IMPORTS.get(n, ()), *LAUNCH_IMPORTS.get(n, ())}) for n in missing})


def test_package_xml_declares_the_rosdep_key_of_each_python_library() -> None:
    _, libraries, _ = _classify()
    assert {"numpy", "yaml", "serial", "matplotlib", "defusedxml"} <= libraries  # each really imported
    keys = {PYTHON_LIBRARIES[m] for m in libraries} - {None}
    missing = keys - _exec_depends()
    assert not missing, f"package.xml lacks exec_depend {sorted(missing)}"


def test_setup_py_requires_the_distribution_of_each_python_library() -> None:
    """Installed by pip, key or not: each imported library's distribution is required by setup.py."""
    from importlib.metadata import packages_distributions

    from setup_info import declared_distributions

    _, libraries, _ = _classify()
    dists = packages_distributions()
    declared = declared_distributions()
    for module in sorted(libraries):
        names = {d.lower().replace("_", "-") for d in dists.get(module, [])}
        assert names, f"{module} is not installed here"
        assert names & declared, f"setup.py requires none of {sorted(names)} (imported as {module})"


def test_every_exec_depend_is_used() -> None:
    ros, libraries, _ = _classify()
    launch = {n for n in LAUNCH_IMPORTS if n not in sys.stdlib_module_names}
    used = ros | launch | {PYTHON_LIBRARIES[m] for m in libraries} | set(NOT_IMPORTED)
    stale = _exec_depends() - used
    assert not stale, f"package.xml declares {sorted(stale)}, which nothing imports"


def test_every_module_says_what_it_is() -> None:
    """Each module of the package opens with a docstring whose first line is one sentence."""
    for path in sorted((REPO / "bha_advisor").rglob("*.py")):
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
        assert doc, f"{path.relative_to(REPO)} has no module docstring"
        first = doc.splitlines()[0]
        assert len(first) > 20 and not first.startswith(" "), f"{path.relative_to(REPO)}: {first!r}"
