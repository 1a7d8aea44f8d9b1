"""tools/demo_live.py's choices: the params a bag runs with and the bit depth it prints."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

from bha_advisor.params.config import CASE_STUDY_CONFIG
from bha_advisor.params.table import read_params_file

REPO = Path(__file__).resolve().parents[1]


def _demo() -> ModuleType:
    spec = importlib.util.spec_from_file_location("demo_live", REPO / "tools" / "demo_live.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("demo_live", module)
    spec.loader.exec_module(module)
    return module


def test_the_bundled_params_of_a_bag() -> None:
    """A bag's own <stem>_params.yaml when it has one, else the package's; both give the
    assembly in full (the node refuses anything less)."""
    demo = _demo()
    own, origin = demo.bundled_params(REPO / "bags" / "volve_f9a_12in.mcap")
    assert own == REPO / "bags" / "volve_f9a_12in_params.yaml" and origin == "the bag's own"
    package, origin = demo.bundled_params(REPO / "bags" / "damaged.mcap")  # no damaged_params.yaml
    assert package == CASE_STUDY_CONFIG and "package" in origin
    assert read_params_file(package).warnings() == []  # every parameter of the assembly given
    assert read_params_file(own)["actuator.force_max_n"] == 20000.0  # the bridge's ratio -> force


def test_the_bit_depth_printed() -> None:
    """The rig's bit depth; else ~ survey md + sensor to bit; else '?' (never the survey md)."""
    demo = _demo()
    assert demo.bit_depth_text(1520.25, 1500.0, 15.0) == "   1520.2 m"
    assert demo.bit_depth_text(math.nan, 1500.0, 15.0) == "~  1515.0 m"
    assert demo.bit_depth_text(math.nan, math.nan, 15.0).strip() == "? m"
