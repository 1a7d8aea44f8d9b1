"""--units si|field on predict, steer and replay; commands say where they wrote; play/record progress."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bha_advisor.bag.bags import BagWriter
from bha_advisor.msgs.messages import INPUT_TOPICS, sample_to_dict
from bha_advisor.twin.advisor import WobSample
from bha_advisor.units import DEG_PER_100FT_PER_DEG_PER_30M, N_PER_KLB, UnitSystem, unit_system

REPO = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "bha_advisor.cli"]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300, check=False)


def value(text: str, key: str) -> float:
    m = re.search(rf"^{re.escape(key)}\s+([+-]?[0-9.]+)", text, re.M)
    assert m, (key, text)
    return float(m.group(1))


def test_unit_systems() -> None:
    si, field = unit_system("si"), unit_system("field")
    assert isinstance(si, UnitSystem) and si.rate_per_deg_per_30m == 1.0
    assert field.depth_per_m == pytest.approx(1 / 0.3048) and field.force_per_n == pytest.approx(
        1 / 4448.2216152605
    )
    assert field.rate_per_deg_per_30m == pytest.approx(30.48 / 30.0)
    with pytest.raises(ValueError, match="units 'imperial'"):
        unit_system("imperial")


def test_predict_and_steer_in_field_units_state_the_unit() -> None:
    common = ("--wob-kn", "150", "--inclination-deg", "30")
    js = json.loads(run("predict", *common, "--rss-force-kn", "2", "--json").stdout)
    field = run("predict", *common, "--rss-force-kn", "2", "--units", "field")
    assert field.returncode == 0, field.stderr
    assert "deg/100 ft" in field.stdout and "units" in field.stdout and "deg/30 m" not in field.stdout
    assert value(field.stdout, "build rate") == pytest.approx(js["build_rate_deg_per_100ft"], abs=1e-4)
    st = json.loads(run("steer", *common, "--target-dls-deg-per-30m", "0.1", "--json").stdout)
    sf = run("steer", *common, "--target-dls-deg-per-30m", "0.1", "--units", "field")
    assert "klbf" in sf.stdout
    assert value(sf.stdout, "command force") == pytest.approx(st["force_n"] / N_PER_KLB, abs=1e-3)
    si = run("steer", *common, "--target-dls-deg-per-30m", "0.1")
    assert (
        value(si.stdout, "command force") == pytest.approx(st["force_kn"], abs=1e-3)
        and "units" not in si.stdout
    )


def test_replay_in_field_units_and_says_where(tmp_path: Path) -> None:
    out = tmp_path / "r"
    res = run(
        "replay",
        str(REPO / "bags" / "synthetic.mcap"),
        "--out",
        str(out),
        "--units",
        "field",
        "--no-progress",
    )
    assert res.returncode == 0, res.stderr
    assert f"wrote {out}/advisories.mcap, metadata.yaml, summary.json, summary.txt" in res.stdout
    summary = json.loads((out / "summary.json").read_text())
    row = next(line for line in res.stdout.splitlines() if line.startswith("all "))
    mae = float(row.split()[4])
    assert "deg/100 ft" in res.stdout
    assert mae == pytest.approx(
        summary["scores"]["all"]["mae_deg_per_30m"] * DEG_PER_100FT_PER_DEG_PER_30M, abs=1e-3
    )


def test_progress_line_counts_rate_elapsed_and_position() -> None:
    from bha_advisor.ros.live import LiveProgress

    s = io.StringIO()
    p = LiveProgress("played", bag_span_s=10.0, total=40, stream=s, enabled=True)
    p.update(10, 2.5, force=True)
    p.close(40, 10.0)
    text = s.getvalue()
    assert "played 10/40 messages" in text and "played 40/40 messages" in text
    assert re.search(r"[0-9.]+ msg/s, elapsed [0-9.]+ s, bag position 10.0/10.0 s", text)
    assert text.endswith("\n")
    quiet = io.StringIO()
    LiveProgress("recorded", stream=quiet).close(5)  # StringIO is no terminal: off by default
    assert quiet.getvalue() == ""


def test_play_shows_progress_and_quiet_silences_it(tmp_path: Path) -> None:
    bag = tmp_path / "short.mcap"
    with BagWriter(bag) as w:
        for k in range(20):
            smp = WobSample(1_000_000_000 + k * 20_000_000, 150e3 + k, 1000.0 + 0.1 * k)
            type_name, d = sample_to_dict(smp)
            w.write(INPUT_TOPICS[type_name], type_name, d, smp.stamp_ns)
    shown = subprocess.run(
        [*CLI, "play", str(bag), "--wait-subscribers", "0"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert shown.returncode == 0 and "played 20 messages" in shown.stdout, shown.stderr
    assert "played 20/20 messages" not in shown.stderr  # stderr is a pipe here: no progress line
    script = (
        "import sys; from bha_advisor.ros.live import play; "
        f"play({str(bag)!r}, wait_subscribers_s=0.0, progress=True)"
    )
    forced = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=False
    )
    assert forced.returncode == 0, forced.stderr
    assert "played 20/20 messages" in forced.stderr and "bag position 0.4/0.4 s" in forced.stderr
    quiet = subprocess.run(
        [*CLI, "play", str(bag), "--wait-subscribers", "0", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
