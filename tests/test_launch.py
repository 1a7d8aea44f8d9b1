"""The launch files, checked without a launch installation (none installs from PyPI here).

What can be checked is checked on the files' syntax trees: each parses and defines
``generate_launch_description``; setup.py installs each into share/bha_advisor/launch; every
executable it starts is a console script of setup.py, under the node name that program uses
(the node refuses a params file with no section for its name); every parameter given inline is
one that node declares; every launch argument it reads is declared; every file it names in the
package's share folder is installed by setup.py, and a params file loads with the project's
params loader into a parameter set that builds a model.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest
from setup_info import REPO, console_scripts, installed_files, setup_kwargs

from bha_advisor.params.table import NODE_ONLY_PARAMS, SPECS, build_from_params, params_from_yaml

LAUNCH_DIR = REPO / "launch"
LAUNCH_FILES = sorted(LAUNCH_DIR.glob("*.launch.py"))
PACKAGE = "bha_advisor"


def _call_name(node: ast.Call) -> str:
    f = node.func
    return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""


def _const_kw(call: ast.Call, name: str) -> str | None:
    for kw in call.keywords:
        if kw.arg == name and isinstance(kw.value, ast.Constant) and isinstance(kw.value.value, str):
            return kw.value.value
    return None


def _calls(tree: ast.AST, *names: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and _call_name(n) in names]


def _node_parameters(module: str) -> set[str]:
    """The parameter names the node of a console script's module declares."""
    mod = importlib.import_module(module)
    if hasattr(mod, "BRIDGE_PARAMS"):
        return {p.name for p in mod.BRIDGE_PARAMS}
    return set(SPECS) | NODE_ONLY_PARAMS


def _share_paths(tree: ast.AST) -> list[str]:
    """``os.path.join(get_package_share_directory("bha_advisor"), "a", "b")`` -> ``share/bha_advisor/a/b``."""
    out = []
    for call in _calls(tree, "join"):
        if not call.args or not isinstance(call.args[0], ast.Call):
            continue
        first = call.args[0]
        if _call_name(first) != "get_package_share_directory":
            continue
        assert isinstance(first.args[0], ast.Constant) and first.args[0].value == PACKAGE, ast.dump(first)
        parts = [a.value for a in call.args[1:] if isinstance(a, ast.Constant)]
        assert len(parts) == len(call.args) - 1, "a share path made of constants"
        out.append("/".join(["share", PACKAGE, *parts]))
    return out


def test_the_launch_files_are_there_and_installed() -> None:
    names = {p.name for p in LAUNCH_FILES}
    assert {"advisor.launch.py", "advisor_wits.launch.py", "advisor_lifecycle.launch.py"} <= names
    installed = {dest: {Path(s).name for s in srcs} for dest, srcs in setup_kwargs()["data_files"]}
    assert installed.get(f"share/{PACKAGE}/launch") == names


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_parses_and_defines_the_description(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    assert ast.get_docstring(tree), "a module docstring saying how to launch it"
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_node_is_an_entry_point_under_its_own_name(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    scripts = console_scripts()
    nodes = _calls(tree, "Node", "LifecycleNode")
    assert nodes, "a launch file starts at least one node"
    for call in nodes:
        assert _const_kw(call, "package") == PACKAGE
        exe = _const_kw(call, "executable")
        assert exe in scripts, f"{exe!r} is not a console script of setup.py ({sorted(scripts)})"
        module = scripts[exe].split(":")[0]
        node_name = importlib.import_module(module).NODE_NAME
        assert _const_kw(call, "name") == node_name, f"{exe} runs node {node_name!r}"
        declared = _node_parameters(module)
        for kw in call.keywords:
            if kw.arg != "parameters":
                continue
            assert isinstance(kw.value, ast.List)
            for item in kw.value.elts:
                if isinstance(item, ast.Dict):
                    keys = {k.value for k in item.keys if isinstance(k, ast.Constant)}
                    assert len(keys) == len(item.keys)
                    assert keys <= declared, f"{exe} does not declare {sorted(keys - declared)}"
        if _call_name(call) == "LifecycleNode":
            assert module.endswith(".lifecycle"), f"{exe} is not the managed node"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_launch_argument_read_is_declared(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    declared = {c.args[0].value for c in _calls(tree, "DeclareLaunchArgument")
                if c.args and isinstance(c.args[0], ast.Constant)}
    read = {c.args[0].value for c in _calls(tree, "LaunchConfiguration")
            if c.args and isinstance(c.args[0], ast.Constant)}
    assert read, "the launch file takes its settings from launch arguments"
    assert read <= declared, f"read but not declared: {sorted(read - declared)}"
    assert declared <= read, f"declared but never used: {sorted(declared - read)}"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_file_named_is_installed_and_a_params_file_loads(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    shares = _share_paths(tree)
    assert shares, "the default params file comes from the package's share folder"
    installed = installed_files()
    node_names = {importlib.import_module(console_scripts()[exe].split(":")[0]).NODE_NAME
                  for exe in (_const_kw(c, "executable") for c in _calls(tree, "Node", "LifecycleNode"))
                  if exe in console_scripts()}
    for share in shares:
        assert share in installed, f"{share} is not installed by setup.py"
        source = installed[share]
        assert source.is_file(), source
        if source.suffix == ".yaml":
            values = params_from_yaml(source, "bha_advisor")  # the advisor's section
            assert "bha_advisor" in node_names
            build_from_params(values)  # raises ParameterError for a set that builds no model
