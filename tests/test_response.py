"""The tool-response check (twin/response.py) against known truth: synthetic holes drilled by a
tool that responds and by one that does not, and the Volve F-10 reports' words."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
from pathlib import Path

import pytest

from bha_advisor.jobs.steering_response import check_bag
from bha_advisor.model.rss_command import RssCommand, wrap_toolface_rad
from bha_advisor.params.table import params_from_yaml
from bha_advisor.twin.response import STEERING_NO_RESPONSE, ResponseConfig, Station, check_response
from bha_advisor.units import dls_deg_per_30m_to_curvature

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
RATED = dls_deg_per_30m_to_curvature(3.0)  # 1/m at 100 %
STEP_M = 10.0
SIGMA_INC_RAD = math.radians(0.05)  # survey noise of the synthetic stations
SIGMA_AZI_RAD = math.radians(0.1)


def _hole(build_per_m: float, right_per_m: float, since_md: float, seed: int, n: int = 8,
          inc0_deg: float = 30.0) -> list[Station]:
    """Stations every STEP_M from 1000 m: straight to ``since_md``, then the given curvature
    (integrated in small steps: d(theta)/ds = K_b, d(alpha)/ds = K_r / sin(theta)), plus noise."""
    rng = random.Random(seed)
    inc, azi, md = math.radians(inc0_deg), math.radians(120.0), 1000.0
    out = []
    ds = 0.1
    for k in range(n + 1):
        target = 1000.0 + k * STEP_M
        while md < target - 1e-9:
            if md >= since_md:
                inc += build_per_m * ds
                azi += right_per_m / math.sin(inc) * ds
            md += ds
        out.append(Station(target, inc + rng.gauss(0.0, SIGMA_INC_RAD), azi + rng.gauss(0.0, SIGMA_AZI_RAD)))
    return out


CMD = RssCommand(1.0, wrap_toolface_rad(math.radians(342.0)))


@pytest.mark.parametrize("seed", range(5))
def test_a_tool_that_responds_is_not_flagged_and_its_rate_is_measured(seed: int) -> None:
    kb, kr = RATED * math.cos(CMD.toolface_rad), RATED * math.sin(CMD.toolface_rad)
    stations = _hole(kb, kr, 1005.0, seed)
    assert check_response(stations[:2], CMD, 1005.0, RATED) is None  # 1000-1010 m: half before the command
    for k in range(3, len(stations) + 1):
        v = check_response(stations[:k], CMD, 1005.0, RATED)
        assert v is not None and not v.no_response, v.reason
        assert abs(v.measured_per_m[0] - kb) < 3 * v.measured_sigma_per_m[0]  # the truth inside 3 sigma
        assert abs(v.measured_per_m[1] - kr) < 3 * v.measured_sigma_per_m[1]


@pytest.mark.parametrize("seed", range(5))
def test_a_tool_that_does_not_respond_is_flagged_with_the_reason_in_words(seed: int) -> None:
    stations = _hole(0.0, 0.0, 1005.0, seed)
    verdicts = [check_response(stations[:k], CMD, 1005.0, RATED) for k in range(3, len(stations) + 1)]
    assert all(v is not None and v.no_response for v in verdicts), [v.reason for v in verdicts if v]
    last = verdicts[-1]
    assert last is not None
    assert last.reason.startswith("commanded 342°/100 % since 1005 m: "
                                  "expected +2.9 deg/30 m build, -0.9 right")
    assert "the tool is not responding: less than commanded" in last.reason
    assert abs(last.measured_per_m[0]) < 3 * last.measured_sigma_per_m[0]  # a straight hole, within 3 sigma


def test_a_response_in_another_direction_is_flagged_as_such() -> None:
    build = RssCommand(1.0, 0.0)
    stations = _hole(RATED, RATED, 1000.0, 1)  # builds as commanded, and turns right as much
    v = check_response(stations, build, 1000.0, RATED)
    assert v is not None and v.no_response and abs(v.z_side) > 3 and v.z_short < 3
    assert "another direction than commanded" in v.reason


def test_the_assembly_tendency_is_part_of_the_expectation() -> None:
    """A drop of the assembly's own, commanded away: the tool that adds its rating is responding."""
    base = -dls_deg_per_30m_to_curvature(1.0)
    stations = _hole(base + RATED, 0.0, 1000.0, 2)
    v = check_response(stations, RssCommand(1.0, 0.0), 1000.0, RATED, (base, 0.0))
    assert v is not None and not v.no_response, v.reason
    v0 = check_response(stations, RssCommand(1.0, 0.0), 1000.0, RATED)  # tendency left out: expects too much
    assert v0 is not None and v0.z_short > v.z_short + 1.0


def test_no_verdict_without_an_interval_or_a_command() -> None:
    stations = _hole(0.0, 0.0, 1000.0, 3, n=3)
    assert check_response(stations, RssCommand(0.0, 0.0), 1000.0, RATED) is None  # neutral commands nothing
    assert check_response(stations, CMD, 1025.0, RATED) is None  # no interval after 1025 m
    assert check_response(stations, CMD, 1000.0, RATED, until_md_m=1005.0) is None


def test_the_window_keeps_the_last_metres() -> None:
    stations = _hole(0.0, 0.0, 1000.0, 4, n=8)
    v = check_response(stations, CMD, 1000.0, RATED, cfg=ResponseConfig(window_m=30.0))
    assert v is not None and v.intervals == 3 and v.window_from_m == 1050.0 and v.md_m == 1080.0


def test_f10_the_twin_says_what_the_reports_say() -> None:
    """17 1/2 in, 1405-1463 m: "no response from powerdrive" (342 and 270 deg at 100 %): flagged.
    8 1/2 in, 4170-4205 m at 80 % right: "obtained right hand movement": not flagged."""
    rows17 = check_bag(BAGS / "volve_f10_17in.mcap", params_from_yaml(BAGS / "volve_f10_17in_params.yaml"))
    rows8 = check_bag(BAGS / "volve_f10_8in.mcap", params_from_yaml(BAGS / "volve_f10_8in_params.yaml"))
    assert {r["since_md_m"] for r in rows17} == {1405.0, 1443.0}
    assert all(r["flag"] == STEERING_NO_RESPONSE for r in rows17), [r["reason"] for r in rows17]
    late = [r for r in rows8 if r["since_md_m"] == 4170.0]
    assert late and not any(r["flag"] for r in late), [r["reason"] for r in late]
    assert all(r["measured_right_deg_per_30m"] > 0 for r in late)  # it turned right, as the report says


def test_cli_steering_response_json(tmp_path: Path) -> None:
    cli = [sys.executable, "-m", "bha_advisor.cli", "steering-response"]
    res = subprocess.run([*cli, str(BAGS / "volve_f10_17in.mcap"), "--json"], capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["params"].endswith("volve_f10_17in_params.yaml")  # the bag's own params, found beside it
    assert doc["checks"] and doc["checks"][0]["reason"].startswith("commanded 342°/100 % since 1405 m")
    bad = subprocess.run([*cli, str(tmp_path / "none.mcap")], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
