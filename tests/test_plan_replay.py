"""``replay --plan``: the summary's plan block against an independent computation.

The synthetic bag drills against its bundled hold plan (a straight line from its first
survey): the stations are read with rosbags, positioned with wellpathpy's minimum curvature,
and their distance to the line split on its high-side and right vectors in closed form.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import wellpathpy.mincurve as wellpathpy_mincurve  # the test extra (setup.py): an independent check
from rosbags.highlevel import AnyReader

from bha_advisor.jobs.replay import replay
from bha_advisor.units import DEG_PER_RAD, DLS_COURSE_30M_M

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / "bags"
TOL_M = 1e-6


def rosbags_surveys(bag: Path) -> np.ndarray:
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/survey"]
        rows = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
    return np.array([(m.md_m, m.inclination_rad, m.azimuth_rad) for m in rows])


def test_synthetic_against_its_hold_plan(tmp_path: Path) -> None:
    params = {"advisor.plan_file": str(BAGS / "synthetic_plan.csv")}
    res = replay(BAGS / "synthetic.mcap", tmp_path / "out", params)
    block = json.loads((tmp_path / "out" / "summary.json").read_text())["plan"]
    assert block == json.loads(json.dumps(res.plan))
    st = rosbags_surveys(BAGS / "synthetic.mcap")
    inc0, azi0 = st[0, 1], st[0, 2]
    tvd, north, east, _ = wellpathpy_mincurve.minimum_curvature(st[:, 0], st[:, 1] * DEG_PER_RAD,
                                                                st[:, 2] * DEG_PER_RAD)
    q = np.stack([north, east, tvd], axis=1)  # the plan's first station is the first survey: (0, 0, 0)
    t = np.array([math.sin(inc0) * math.cos(azi0), math.sin(inc0) * math.sin(azi0), math.cos(inc0)])
    h = np.array([math.cos(inc0) * math.cos(azi0), math.cos(inc0) * math.sin(azi0), -math.sin(inc0)])
    r = np.array([-math.sin(azi0), math.cos(azi0), 0.0])
    got = block["stations"]
    assert len(got) == len(st) == 21
    for k, s in enumerate(got):
        assert s["md_m"] == st[k, 0]
        assert s["plan_md_m"] == pytest.approx(st[0, 0] + float(q[k] @ t), abs=TOL_M)
        assert s["high_m"] == pytest.approx(float(q[k] @ h), abs=TOL_M)
        assert s["right_m"] == pytest.approx(float(q[k] @ r), abs=TOL_M)
        # the arc back to a straight plan: the dogleg between the station and the plan's direction
        _, _, _, dls = wellpathpy_mincurve.minimum_curvature(
            np.array([0.0, block["look_ahead_m"]]), np.array([st[k, 1], inc0]) * DEG_PER_RAD,
            np.array([st[k, 2], azi0]) * DEG_PER_RAD, course_length=DLS_COURSE_30M_M)
        if k:
            assert s["arc_back_dls_deg_per_30m"] == pytest.approx(float(dls[1]), abs=1e-6)
    last = got[-1]
    assert last["high_m"] > 1.0  # the +5 kN half builds above the hold line (the truth, not a fit)
    assert 90.0 < last["arc_back_toolface_deg"] < 270.0  # back down to 30 deg: a drop
    assert math.isnan(got[0]["high_sigma"]) and got[-1]["high_sigma"] > 0  # sigma 0 at the tie-in
    assert "plan: " in res.table() and "at the last survey, md 1600.0 m" in res.table()


def test_cli_plan_flag_and_refusals(tmp_path: Path) -> None:
    cli = [sys.executable, "-m", "bha_advisor.cli", "replay", str(BAGS / "synthetic.mcap")]
    ok = subprocess.run([*cli, "--out", str(tmp_path / "a"), "--plan", str(BAGS / "synthetic_plan.csv")],
                        capture_output=True, text=True, timeout=600, check=False)
    assert ok.returncode == 0, ok.stderr
    assert "arc back to the plan's direction in 30 m" in ok.stdout
    bad = tmp_path / "plan.csv"
    bad.write_text("md [m],inc [deg],azi [deg]\n1000,30,57\n")
    no = subprocess.run([*cli, "--out", str(tmp_path / "b"), "--plan", str(bad)],
                        capture_output=True, text=True, timeout=600, check=False)
    assert no.returncode != 0 and "at least two stations" in no.stderr and "Traceback" not in no.stderr
    assert not (tmp_path / "b" / "summary.json").exists()
    missing = subprocess.run([*cli, "--out", str(tmp_path / "c"), "--plan", str(tmp_path / "none.csv")],
                             capture_output=True, text=True, timeout=600, check=False)
    assert missing.returncode != 0 and "Traceback" not in missing.stderr
    assert f"plan file {tmp_path / 'none.csv'}: no such file" in missing.stderr


@pytest.mark.parametrize("plan", ["volve_f9a_plan_reconstructed.xml", "volve_f10_plan_reconstructed.xml"])
def test_reconstructed_plans_are_labelled_and_read(plan: str) -> None:
    from bha_advisor.importers.plan import read_plan

    text = (BAGS / plan).read_text()
    assert "RECONSTRUCTED" in text and "not the operator's plan" in text
    p = read_plan(BAGS / plan)
    assert p.md_m[0] == 0.0 and p.md_m.size > 10
    assert plan in (BAGS / "README.md").read_text()


def test_fleet_replay_gives_every_bag_the_plan(tmp_path: Path) -> None:
    plan = BAGS / "volve_f9a_plan_reconstructed.xml"
    bags = [BAGS / "volve_f9a_12in.mcap", BAGS / "volve_f9a_8in.mcap"]
    run = subprocess.run([sys.executable, "-m", "bha_advisor.cli", "replay", *map(str, bags), "--out",
                          str(tmp_path), "--plan", str(plan)], capture_output=True, text=True, timeout=900,
                         check=False)
    assert run.returncode == 0, run.stderr
    for bag in bags:
        summary = next(tmp_path.rglob(f"*{bag.stem}*/summary.json"))
        block = json.loads(summary.read_text())["plan"]
        assert block["file"] == str(plan)
        assert [s["md_m"] for s in block["stations"]] == list(rosbags_surveys(bag)[:, 0])


def test_bit_projection_against_the_plan_with_the_twin_on(tmp_path: Path) -> None:
    """Synthetic: the bit is at the survey when it arrives, so the twin's projected position (its
    own minimum curvature) must give the station's entry; Volve F-9 A: the bit 15 m ahead."""
    syn = {"advisor.plan_file": str(BAGS / "synthetic_plan.csv"), "calibration.mode": "online"}
    block = replay(BAGS / "synthetic.mcap", tmp_path / "s", syn).plan
    for s in block["stations"]:
        b = s["bit"]
        assert b["md_m"] == pytest.approx(s["md_m"], abs=1e-9)
        for key in ("high_m", "right_m", "plan_md_m", "arc_back_dls_deg_per_30m"):
            assert b[key] == pytest.approx(s[key], abs=1e-6), key
    volve = {"advisor.plan_file": str(BAGS / "volve_f9a_plan_reconstructed.xml"),
             "calibration.mode": "online"}
    res = replay(BAGS / "volve_f9a_12in.mcap", tmp_path / "v", volve)
    with AnyReader([tmp_path / "v" / "advisories.mcap"]) as reader:
        advs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    first = {}
    for a in advs:
        if a.survey_md_m not in first and math.isfinite(a.projected_tvd_at_bit_m):
            first[a.survey_md_m] = a.projected_md_at_bit_m
    stations = res.plan["stations"]
    assert [s["bit"]["md_m"] for s in stations] == [first[s["md_m"]] for s in stations]
    assert all(s["bit"]["md_m"] >= s["md_m"] for s in stations)
    assert any(s["bit"]["md_m"] > s["md_m"] + 10.0 for s in stations)
    assert all(s["bit"]["high_sigma"] == s["bit"]["high_sigma"] for s in stations[1:])
    assert "the bit projected from it" in res.table()
