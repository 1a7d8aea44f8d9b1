"""Offline replay: golden advisories, determinism, scoring against the synthetic truth, damage."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from golden_rows import advisory_row, read_golden
from rosbags.highlevel import AnyReader

from bha_advisor.bag.bags import read_all
from bha_advisor.jobs.replay import replay
from bha_advisor.params.table import build_from_params, params_from_yaml
from bha_advisor.twin.advisor import Advisor, SurveySample, WobSample
from bha_advisor.twin.simulate import SimulationSpec, simulate

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
PARAMS = params_from_yaml(REPO / "bha_advisor" / "config" / "advisor_params.yaml")
# Calibration off: the physics-only advisories, which the golden file holds.
OFF = {**PARAMS, "calibration.mode": "off"}
GOLDEN = read_golden()
CLI = Path(sys.executable).with_name("bha-advisor")
# Tolerance of the golden advisories: relative 1e-9 (float64 round-off across numpy/CPU
# versions; the replay itself is deterministic), absolute 1e-12 for values near zero.
GOLDEN_RTOL, GOLDEN_ATOL = 1e-9, 1e-12
STEER_OFFSET_NS = 1_000_000  # the simulator stamps the steering command 1 ms after the WOB


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("syn")
    return out, replay(BAGS / "synthetic.mcap", out, OFF, progress=False)


def test_golden_advisories(synthetic: tuple[Path, object]) -> None:
    """Every advisory of the replay, every field and every reason, equals the golden one."""
    out, _ = synthetic
    msgs, rep = read_all(out / "advisories.mcap")
    assert rep.complete and len(msgs) == len(GOLDEN)
    for k, (m, want) in enumerate(zip(msgs, GOLDEN, strict=True)):
        got = advisory_row(m.log_time_ns, m.decode())
        assert set(want) <= set(got), sorted(set(want) - set(got))
        for key, value in want.items():
            if isinstance(value, float):
                if math.isnan(value):
                    assert math.isnan(got[key]), (k, key)
                else:
                    assert got[key] == pytest.approx(value, rel=GOLDEN_RTOL, abs=GOLDEN_ATOL), (k, key)
            else:  # stamps, status, flags, strings and the reasons: exactly
                assert got[key] == value, (k, key)


def test_replay_is_deterministic(synthetic: tuple[Path, object], tmp_path: Path) -> None:
    out, _ = synthetic
    replay(BAGS / "synthetic.mcap", tmp_path, OFF, progress=False)
    assert (tmp_path / "advisories.mcap").read_bytes() == (out / "advisories.mcap").read_bytes()


def test_advisories_open_in_rosbags(synthetic: tuple[Path, object]) -> None:
    out, result = synthetic
    with AnyReader([out / "advisories.mcap"]) as reader:
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert len(msgs) == result.advisories  # type: ignore[attr-defined]
    assert msgs[-1].formulation == "consistent" and msgs[-1].status in (0, 1)


def test_summary_scores_against_surveys(synthetic: tuple[Path, object]) -> None:
    out, result = synthetic
    summary = json.loads((out / "summary.json").read_text())
    assert summary["messages"] == {"/wob": 3553, "/rss_command": 3553, "/survey": 21}
    assert summary["advisories"] == result.advisories  # type: ignore[attr-defined]
    scores = summary["scores"]
    assert set(scores) == {"all", "force +", "neutral", "force -"}
    # The synthetic hole follows the model and survey noise is 0.005 deg per station, so
    # predicted and measured build rates over 30 m agree to a few 0.01 deg/30 m.
    assert scores["all"]["intervals"] == 20
    assert scores["all"]["rms_deg_per_30m"] < 0.03 and abs(scores["all"]["bias_deg_per_30m"]) < 0.01
    assert scores["force +"]["mean_measured_deg_per_30m"] > scores["force -"]["mean_measured_deg_per_30m"]
    assert "MAE" in (out / "summary.txt").read_text()


def test_predictions_match_the_synthetic_truth() -> None:
    """Noise-free inputs, survey projected to the bit: the advisor predicts the true curvature.

    The truth uses the chord inclination at the arc's midpoint; the advisor projects the last
    survey (up to 30 m behind) with the current predicted curvature. Tolerances: rel 1e-5
    where WOB and force have been steady since the last survey; rel 1e-2 in the 30 m after a
    schedule change, where the hole behind the bit was drilled at the old curvature.
    """
    model, settings = build_from_params({**OFF, "advisor.project_survey_to_bit": True})
    quiet = SimulationSpec(
        wob_noise_n=0.0, force_noise_n=0.0, survey_inc_noise_deg=0.0, survey_azi_noise_deg=0.0, dropouts_s=()
    )
    sim = simulate(model, quiet)
    truth = {t["stamp_ns"]: t for t in sim.truth}
    a = Advisor(model, settings)
    checked = 0
    for smp in sim.samples:
        if isinstance(smp, WobSample):
            a.on_wob(smp)
        elif isinstance(smp, SurveySample):
            a.on_survey(smp)
        else:
            adv = a.on_steering(smp)
            t = truth[smp.stamp_ns - STEER_OFFSET_NS]  # the steering sample trails its WOB by 1 ms
            if adv.prediction is None:  # only before the first survey (it trails by 2 ms)
                assert checked == 0
                continue
            since = min(
                (
                    t["md_m"] - (quiet.start_md_m + f * quiet.length_m)
                    for f, _, _ in quiet.schedule
                    if t["md_m"] >= quiet.start_md_m + f * quiet.length_m
                ),
                default=math.inf,
            )
            rel = 1e-5 if since > quiet.survey_interval_m + 1.0 else 1e-2
            assert adv.prediction.curvature_per_m == pytest.approx(t["curvature_per_m"], rel=rel), t["md_m"]
            checked += 1
    assert checked == len(sim.truth) - 1


def test_damaged_bag_replays_the_readable_part_with_a_warning(tmp_path: Path) -> None:
    res = subprocess.run(
        [str(CLI), "replay", str(BAGS / "damaged.mcap"), "--out", str(tmp_path), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert "damaged.mcap: unreadable from byte offset" in res.stderr and "continuing with" in res.stderr
    summary = json.loads(res.stdout)
    assert summary["damage"] and summary["advisories"] > 1000


def test_bad_bag_path_is_a_clear_error(tmp_path: Path) -> None:
    res = subprocess.run(
        [str(CLI), "replay", str(tmp_path / "nope.mcap"), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert (
        res.returncode == 2 and "nope.mcap: cannot be opened" in res.stderr and "Traceback" not in res.stderr
    )
