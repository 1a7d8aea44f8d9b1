"""Test helper: the arguments setup.py gives setuptools.setup(), as setuptools would get them."""

from __future__ import annotations

import contextlib
import functools
import runpy
from pathlib import Path
from typing import Any

import setuptools

REPO = Path(__file__).resolve().parents[1]


@functools.cache
def setup_kwargs() -> dict[str, Any]:
    """Run setup.py (in the repository, so its globs see the files) and keep what it passes."""
    captured: dict[str, Any] = {}
    original = setuptools.setup
    setuptools.setup = lambda **kwargs: captured.update(kwargs)
    try:
        with contextlib.chdir(REPO):
            runpy.run_path(str(REPO / "setup.py"), run_name="__main__")
    finally:
        setuptools.setup = original
    assert captured, "setup.py did not call setuptools.setup()"
    return captured


def console_scripts() -> dict[str, str]:
    """Console-script name -> ``module:function``."""
    entries = setup_kwargs()["entry_points"]["console_scripts"]
    return dict((s.strip() for s in e.split("=", 1)) for e in entries)  # type: ignore[misc]


def installed_files() -> dict[str, Path]:
    """Install path (``share/bha_advisor/config/advisor_params.yaml``) -> the file in the repository."""
    out: dict[str, Path] = {}
    for dest, sources in setup_kwargs()["data_files"]:
        for src in sources:
            out[f"{dest}/{Path(src).name}"] = REPO / src
    return out


def declared_distributions() -> set[str]:
    """The distribution names setup.py requires, install or extra, normalised (PEP 503)."""
    import re

    kw = setup_kwargs()
    reqs = [*kw["install_requires"], *(r for extra in kw["extras_require"].values() for r in extra)]
    return {re.sub(r"[-_.]+", "-", re.split(r"[\[<>=!~ ;]", r, maxsplit=1)[0]).lower() for r in reqs}
