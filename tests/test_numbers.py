"""The syntax of a number in a text input (bha_advisor/io/numbers.py), and every reader using it:
a cell Python's float() would take but nobody writes as a number (1_0, full-width digits) is
refused by name in a CSV log, a LAS file, a survey CSV, a WITSML trajectory and a WITS frame."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bha_advisor.io.numbers import read_number
from bha_advisor.rig.wits import parse_value

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "volve"
XML = DATA / "F-9A_trajectory_witsml141.xml"
USROP = DATA / "USROP_A_0_F-9A_depth_md_wob_rop.csv"
VOLVE_MAP = REPO / "bags" / "volve_usrop_map.yaml"
CLI = Path(sys.executable).with_name("bha-advisor")
FAKE_NUMBERS = ["1_0", "1_000.5", "\uff11\uff10", "\u0661\u0660", "0x10", "1e", "--1", "1.2.3", "1 0",
                "\u00b2"]


def _reference(text: str, words: bool) -> float | None:
    """What a plain decimal reader returns, by a separate definition: ASCII digits, one point,
    an optional exponent; the float words when allowed."""
    t = text.strip()
    mantissa, _, exponent = t.lower().partition("e")
    body = mantissa[1:] if mantissa[:1] in ("+", "-") else mantissa
    ok = (bool(body) and body != "." and body.count(".") <= 1 and all(c in "0123456789." for c in body)
          and ("e" not in t.lower() or re.fullmatch(r"[+-]?[0-9]+", exponent) is not None))
    if words and (t[1:] if t[:1] in ("+", "-") else t).lower() in ("nan", "inf", "infinity"):
        ok = True
    return float(t) if ok else None


@given(st.one_of(st.text(alphabet="0123456789+-.eE_ x\uff11\u0661naifty", max_size=12),
                 st.floats(allow_nan=True).map(repr), st.sampled_from(FAKE_NUMBERS)),
       st.booleans())
def test_read_number_takes_plain_decimals_only(text: str, words: bool) -> None:
    want = _reference(text, words)
    if want is None:
        with pytest.raises(ValueError, match="not a plain decimal"):
            read_number(text, words=words)
    else:
        got = read_number(text, words=words)
        assert got == want or (math.isnan(got) and math.isnan(want))


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_every_float_repr_reads_back(x: float) -> None:
    assert read_number(repr(x)) == x


@pytest.mark.parametrize("fake", FAKE_NUMBERS[:4])
def test_wits_value_refuses_what_the_importers_refuse(fake: str) -> None:
    with pytest.raises(ValueError):
        parse_value(fake)


def _import(tmp_path: Path, *, log: Path = USROP, surveys: Path = XML, log_map: Path = VOLVE_MAP,
            ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CLI), "import", "--surveys", str(surveys), "--log", str(log), "--log-map",
                           str(log_map), "--out", str(tmp_path / "o.mcap")],
                          capture_output=True, text=True, timeout=120, check=False)


def _refused(res: subprocess.CompletedProcess[str], tmp_path: Path, *words: str) -> None:
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert all(w in res.stderr for w in words), res.stderr
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.parametrize("fake", ["1_0", "\uff11\uff10"])
def test_a_csv_log_cell_that_is_not_a_plain_number_is_refused_naming_row_and_column(
        tmp_path: Path, fake: str) -> None:
    lines = USROP.read_text(encoding="utf-8").splitlines()
    cells = lines[40].split(",")
    wob = lines[0].split(",").index("Weight on Bit kkgf")
    cells[wob] = fake
    lines[40] = ",".join(cells)
    log = tmp_path / "log.csv"
    log.write_text("\n".join(lines) + "\n", encoding="utf-8")
    _refused(_import(tmp_path, log=log), tmp_path, "log.csv", "Weight on Bit kkgf", repr(fake))


LAS_HEAD = ("~Version\nVERS. 2.0:\nWRAP. NO:\n~Well\nSTRT.m 500:\nSTOP.m 503:\nSTEP.m 1:\nNULL. -999.25:\n"
            "~Curve\nDEPT.m :\nWOB.kN :\nROP.m/h :\n~A\n")
LAS_MAP = ('format: las\nindex: depth\nfields:\n  md: DEPT\n  wob: WOB\n  rop: ROP\n'
           'start_utc: "2016-09-29T00:00:00Z"\nmin_rop_m_per_h: 1.0\nsensor_to_bit_m: 15.0\n'
           'steer_period_s: 5.0\n')


def test_a_las_value_that_is_not_a_plain_number_is_refused_naming_the_line(tmp_path: Path) -> None:
    m = tmp_path / "las_map.yaml"
    m.write_text(LAS_MAP, encoding="utf-8")
    good = tmp_path / "good.las"
    good.write_text(LAS_HEAD + "500 100 20\n501 100 20\n502 100 20\n503 100 20\n", encoding="utf-8")
    assert _import(tmp_path, log=good, log_map=m).returncode == 0
    (tmp_path / "o.mcap").unlink()
    bad = tmp_path / "bad.las"
    bad.write_text(LAS_HEAD + "500 100 20\n501 1_00 20\n502 100 20\n503 100 20\n", encoding="utf-8")
    _refused(_import(tmp_path, log=bad, log_map=m), tmp_path, "bad.las line 15", "'1_00'")


def test_a_survey_depth_that_is_not_a_plain_number_is_refused_in_csv_and_witsml(tmp_path: Path) -> None:
    s = tmp_path / "s.csv"
    s.write_text("md [m],inc [deg],azi [deg]\n500,1,10\n5_30,1.5,10\n560,2,10\n", encoding="utf-8")
    _refused(_import(tmp_path, surveys=s), tmp_path, "s.csv line 3", "'5_30'")
    text = XML.read_text(encoding="utf-8")
    first = re.search(r'<md uom="m">([0-9]+)\.', text)
    assert first is not None
    x = tmp_path / "t.xml"
    x.write_text(text.replace(first.group(0), f'<md uom="m">{first.group(1)[:-1]}_{first.group(1)[-1]}.', 1),
                 encoding="utf-8")
    _refused(_import(tmp_path, surveys=x), tmp_path, "t.xml", "<md>", "_")
