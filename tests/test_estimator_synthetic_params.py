"""bags/synthetic_params.yaml: the synthetic truth bag's own params, its tool rated as its truth drills.

- The file is what tools/make_bags.py writes from the shipped params (byte for byte), and every
  parameter but the rating is the shipped one.
- Its rating, computed independently from the model's curvature per newton at 100 kN WOB,
  horizontal, times the actuator's full force, implies a steering gain of exactly 1 (the truth's).
- Replayed online with it, the synthetic bag's tool responds (no ``STEERING_NO_RESPONSE``);
  with the package's rating (a real tool's 6 deg/30 m) the steered advisories are flagged.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path
from types import ModuleType

import pytest

from bha_advisor.jobs.replay import replay
from bha_advisor.params.config import CASE_STUDY_CONFIG
from bha_advisor.params.table import build_from_params, params_from_yaml, rated_steering_gain
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
OWN = BAGS / "synthetic_params.yaml"
NOMINAL_WOB_N = 100e3  # the steering prior's reference WOB (MODEL.md §11), typed here independently
RATING = "actuator.rated_dls_deg_per_30m"


def _make_bags() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_bags", REPO / "tools" / "make_bags.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("make_bags", module)
    spec.loader.exec_module(module)
    return module


def test_the_file_is_generated_from_the_shipped_params(tmp_path: Path) -> None:
    fresh = tmp_path / "synthetic_params.yaml"
    rated = _make_bags().write_synthetic_params(fresh)
    assert fresh.read_bytes() == OWN.read_bytes()  # rebuild it with tools/make_bags.py
    own, shipped = params_from_yaml(OWN), params_from_yaml(CASE_STUDY_CONFIG)
    assert own[RATING] == rated
    assert {k: v for k, v in own.items() if k != RATING} == {k: v for k, v in shipped.items() if k != RATING}


def test_its_rating_is_the_truth_physics_at_full_force() -> None:
    params = params_from_yaml(OWN)
    model, _ = build_from_params(params)
    k_per_n = model.predict(NOMINAL_WOB_N, 0.0, 0.5 * math.pi).curvature_per_newton_force
    k_full_per_m = k_per_n * model.force_max_n
    assert params[RATING] == pytest.approx(k_full_per_m * DEG_PER_RAD * DLS_COURSE_30M_M, rel=1e-12)
    assert 0.1 < params[RATING] < 0.3  # the thesis physics: ~0.2 deg/30 m at 7.5 kN (MODEL.md §11)
    assert rated_steering_gain(params, model) == pytest.approx(1.0, rel=1e-12)
    assert rated_steering_gain(params_from_yaml(CASE_STUDY_CONFIG), model) > 20.0  # a real tool's rating


def _no_response(params: dict[str, object], out: Path) -> tuple[int, int]:
    replay(BAGS / "synthetic.mcap", out, {**params, "calibration.mode": "online"}, progress=False)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    return int(summary["flags"].get("STEERING_NO_RESPONSE", 0)), int(summary["advisories"])


def test_the_synthetic_tool_responds_at_its_own_rating(tmp_path: Path) -> None:
    own, n_own = _no_response(params_from_yaml(OWN), tmp_path / "own")
    package, n_package = _no_response(params_from_yaml(CASE_STUDY_CONFIG), tmp_path / "package")
    assert n_own == n_package > 0
    assert own == 0
    assert package > n_package // 4  # the steered two thirds of the well, at 37x the rating
