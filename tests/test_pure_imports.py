"""Imports run downward only: each layer imports with the layers above it blocked.

Every module of ``model``, ``well``, ``twin`` and ``io`` imports with rclpy, rerun, mcap,
mcap_ros2 and yaml blocked; ``msgs``, ``params``, ``bag``, ``rig`` and ``importers`` with rclpy
and rerun blocked (and the file formats they do not read); ``jobs`` and ``view`` with rclpy
blocked. Each check runs in a fresh interpreter, so nothing leaks between layers.
"""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "bha_advisor"

BLOCKER = """
import sys, importlib
BLOCKED = set({blocked!r})
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCKED:
            raise ImportError('blocked in this test: ' + name)
        return None
sys.meta_path.insert(0, _Block())
for name in {modules!r}:
    importlib.import_module(name)
leaked = sorted({{k.split('.')[0] for k in sys.modules}} & BLOCKED)
assert not leaked, leaked
print('ok', len({modules!r}))
"""

ROS = ["rclpy", "rosidl_runtime_py", "std_msgs", "bha_advisor_msgs", "diagnostic_msgs", "rcl_interfaces",
       "builtin_interfaces"]
FORMATS = ["rerun", "mcap", "mcap_ros2", "yaml", "lasio", "defusedxml", "matplotlib", "dask"]
LAYERS = {
    "model": ROS + FORMATS,
    "well": ROS + FORMATS,
    "twin": ROS + FORMATS,
    "io": ROS + FORMATS,
    "msgs": [*ROS, "rerun", "matplotlib", "dask", "lasio", "defusedxml"],
    "params": [*ROS, "rerun", "matplotlib", "dask", "mcap", "mcap_ros2", "lasio", "defusedxml"],
    "bag": [*ROS, "rerun", "matplotlib", "dask", "lasio", "defusedxml"],
    "rig": [*ROS, "rerun", "matplotlib", "dask", "lasio"],
    "importers": [*ROS, "rerun", "matplotlib", "dask"],
    "jobs": ROS,
    "view": ROS,
}


def run_python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          check=False)


def modules_of(layer: str) -> list[str]:
    names = [f"bha_advisor.{layer}"]
    for info in pkgutil.walk_packages([str(PACKAGE / layer)], prefix=f"bha_advisor.{layer}."):
        names.append(info.name)
    return names


@pytest.mark.parametrize("layer", sorted(LAYERS))
def test_layer_imports_with_upper_layers_blocked(layer: str) -> None:
    modules = modules_of(layer)
    assert len(modules) >= 2, f"layer {layer} has no modules"
    code = BLOCKER.format(blocked=LAYERS[layer], modules=modules)
    res = run_python(code)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == f"ok {len(modules)}"


def test_model_solves_without_rclpy() -> None:
    code = BLOCKER.format(blocked=ROS, modules=["bha_advisor.model", "bha_advisor.cli"]) + (
        "import bha_advisor.model as m\n"
        "s = m.solve_dimensionless(0.15, 0.15, 0.55, 0.15, 0.425, 75.0, 0.04, 6.0, 14.0, 0.5, 0.4)\n"
        "assert s.kappa > 0\n")
    res = run_python(code)
    assert res.returncode == 0, res.stderr[-2000:]


def test_blocker_really_blocks() -> None:
    """The check itself can fail: a ros module imported in a pure layer is caught."""
    code = BLOCKER.format(blocked=ROS, modules=["bha_advisor.ros.profiles"])
    res = run_python(code)
    assert res.returncode != 0
    assert "blocked in this test" in res.stderr
