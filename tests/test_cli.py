"""The bha-advisor console script, run as a subprocess as a user would."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from bha_advisor.params.config import CASE_STUDY_CONFIG

CLI = Path(sys.executable).with_name("bha-advisor")
# docs/model.md §5: DLS (deg/100 ft), thesis formulation, blocked, theta_m = pi/8.
CASE_STUDY = {
    13.5: (0.0451, 0.0652, 0.0852, 0.1052),
    15.0: (0.0401, 0.0579, 0.0758, 0.0936),
    17.5: (0.0333, 0.0483, 0.0633, 0.0782),
    18.0: (0.0322, 0.0466, 0.0611, 0.0756),
}
FORCES_KN = (0.0, 2.5, 5.0, 7.5)
TONNE_FORCE_KN = 9.81  # kN per tonne-force, with g = 9.81 as in docs/model.md


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CLI), *args], capture_output=True, text=True, timeout=60, check=False)


def three_sig(x: float) -> str:
    return f"{x:.3g}"


@pytest.mark.parametrize("tonnes", sorted(CASE_STUDY))
def test_case_study_table_through_cli(tonnes: float) -> None:
    for force, want in zip(FORCES_KN, CASE_STUDY[tonnes], strict=False):
        res = run("predict", "--config", str(CASE_STUDY_CONFIG), "--wob-kn", str(tonnes * TONNE_FORCE_KN),
                  "--rss-force-kn", str(force), "--inclination-deg", "22.5", "--formulation", "thesis",
                  "--json")
        assert res.returncode == 0, res.stderr
        out = json.loads(res.stdout)
        assert three_sig(out["dls_deg_per_100ft"]) == three_sig(want), (tonnes, force)


def test_predict_json_keys_and_default_formulation() -> None:
    res = run("predict", "--wob-kn", "150", "--rss-force-kn", "5", "--inclination-deg", "22.5", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("curvature_per_m", "dls_deg_per_30m", "dls_deg_per_100ft", "bit_tilt_rad",
                "penetration_inclination_rad", "overgauge", "tendency", "region", "flags"):
        assert key in out
    assert out["formulation"] == "consistent" and out["tendency"] == "build" and out["flags"] == 0
    # consistent gives 0.26-0.31 deg/100 ft at 7.5 kN (docs/model.md §5); 5 kN is lower
    assert 0.2 < out["dls_deg_per_100ft"] < 0.26


def test_predict_table_output() -> None:
    res = run("predict", "--wob-kn", "150", "--rss-force-kn", "5", "--inclination-deg", "22.5",
              "--upper", "free")
    assert res.returncode == 0, res.stderr
    assert "build rate" in res.stdout and "deg/30 m" in res.stdout and "consistent / free" in res.stdout
    assert res.stdout.startswith("OK: ") and "1/m" not in res.stdout and " rad" not in res.stdout


def test_steer_returns_force_and_range() -> None:
    res = run("steer", "--wob-kn", "150", "--inclination-deg", "22.5", "--target-dls-deg-per-30m", "0.1",
              "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["clamped"] is False and out["achieved_dls_deg_per_30m"] == pytest.approx(0.1)
    assert out["achievable_min_deg_per_30m"] < 0.1 < out["achievable_max_deg_per_30m"]
    back = run("predict", "--wob-kn", "150", "--inclination-deg", "22.5", "--rss-force-kn",
               repr(out["force_kn"]), "--json")
    assert json.loads(back.stdout)["build_rate_deg_per_30m"] == pytest.approx(0.1, rel=1e-9)


def test_steer_3d_round_trips_through_predict_toolface() -> None:
    """steer --target-turn gives force + toolface; predict --toolface-deg lands build and turn."""
    res = run("steer", "--wob-kn", "150", "--inclination-deg", "22.5", "--target-dls-deg-per-30m", "0.1",
              "--target-turn-deg-per-30m", "-0.2", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["clamped"] is False and out["model_label"].startswith("3D (toolface superposition")
    assert out["force_kn"] > 0 and out["toolface_rad"] < 0  # a left turn
    back = run("predict", "--wob-kn", "150", "--inclination-deg", "22.5", "--rss-force-kn",
               repr(out["force_kn"]), "--toolface-deg", repr(out["toolface_rad"] * 180 / math.pi), "--json")
    p = json.loads(back.stdout)
    assert p["build_rate_deg_per_30m"] == pytest.approx(0.1, rel=1e-9)
    assert p["turn_rate_deg_per_30m"] == pytest.approx(-0.2, rel=1e-9)
    assert p["dls_deg_per_30m"] > abs(p["build_rate_deg_per_30m"])
    text = run("predict", "--wob-kn", "150", "--inclination-deg", "22.5", "--rss-force-kn", "5",
               "--toolface-deg", "90")
    assert "turn rate" in text.stdout and "curvature toolface" in text.stdout
    planar = run("predict", "--wob-kn", "150", "--inclination-deg", "22.5", "--rss-force-kn", "5")
    assert "turn rate" not in planar.stdout  # the planar table is unchanged


def test_predict_json_is_strict_near_vertical() -> None:
    res = run("predict", "--wob-kn", "150", "--inclination-deg", "0", "--rss-force-kn", "5",
              "--toolface-deg", "45", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert out["turn_rate_deg_per_30m"] is None and out["right_curvature_per_m"] > 0
    assert any("turn rate undefined" in r for r in out["reasons"])


@pytest.mark.parametrize(("args", "needle"), [
    (["predict", "--wob-kn", "-5", "--rss-force-kn", "0", "--inclination-deg", "20"], "wob_n"),
    (["predict", "--wob-kn", "150", "--rss-force-kn", "0", "--inclination-deg", "200"], "inclination_deg"),
    (["predict", "--wob-kn", "nan", "--rss-force-kn", "0", "--inclination-deg", "20"], "not finite"),
    (["predict", "--config", "/nonexistent.yaml", "--wob-kn", "150", "--rss-force-kn", "0",
      "--inclination-deg", "20"], "cannot be read"),
])
def test_bad_input_gives_clear_error_without_traceback(args: list[str], needle: str) -> None:
    res = run(*args)
    assert res.returncode == 2
    assert needle in res.stderr and "Traceback" not in res.stderr


def test_case_study_command_writes_json(tmp_path: Path) -> None:
    out = tmp_path / "cs.json"
    res = run("case-study", "--out", str(out))
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    thesis = {row["wob_t"]: row["dls_deg_per_100ft"] for row in data["tables"]["thesis"]}
    assert [three_sig(v) for v in thesis[13.5]] == [three_sig(v) for v in CASE_STUDY[13.5]]
