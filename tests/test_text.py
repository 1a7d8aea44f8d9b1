"""printable(): names and messages that reach a terminal or a text file; the fleet and replay
summaries and the command line through it, with real bags whose names hold escapes."""

from __future__ import annotations

import shutil
import subprocess
import sys
import unicodedata
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from bha_advisor.jobs.fleet import FLEET_TEXT, run_fleet
from bha_advisor.jobs.replay import SUMMARY_TEXT, replay
from bha_advisor.text import printable

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
CLI = Path(sys.executable).with_name("bha-advisor")
ANSI_NAME = "\x1b[2J\x1b[31mred"  # clears the screen and turns the text red
ROW_NAME = "fake\nfake.mcap      ok      99999"  # a newline: a fake row in the fleet table


def _unsafe(ch: str) -> bool:
    return unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")


def test_plain_names_are_unchanged() -> None:
    for name in ("synthetic.mcap", "volve f9a 12in.mcap", "café-ø.mcap", "井.mcap"):
        assert printable(name) == name


def test_controls_are_escaped_visibly() -> None:
    assert printable(ANSI_NAME) == "\\x1b[2J\\x1b[31mred"
    assert printable("a\nb\r\tc") == "a\\nb\\r\\tc"
    assert printable("\u202egpj.exe") == "\\u202egpj.exe"  # a right-to-left override
    assert printable("a\\nb") == "a\\\\nb"  # a real backslash stays distinct from an escape


@settings(max_examples=2000, deadline=None)
@given(st.text())
def test_printable_is_one_line_of_safe_characters(text: str) -> None:
    out = printable(text)
    assert not any(_unsafe(ch) for ch in out)
    assert len(out.splitlines()) <= 1 and "\x1b" not in out


@settings(max_examples=2000, deadline=None)
@given(st.text(max_size=12), st.text(max_size=12))
def test_distinct_texts_stay_distinct(a: str, b: str) -> None:
    assert (printable(a) == printable(b)) == (a == b)


def _bag_named(folder: Path, stem: str) -> Path:
    p = folder / (stem + ".mcap")
    shutil.copyfile(BAG, p)
    return p


def test_fleet_summary_and_terminal_escape_bag_names(tmp_path: Path) -> None:
    bags_dir = tmp_path / "bags"
    bags_dir.mkdir()
    bags = [_bag_named(bags_dir, ANSI_NAME), _bag_named(bags_dir, ROW_NAME),
            bags_dir / (ANSI_NAME + "gone.mcap")]
    result = run_fleet(bags, tmp_path / "fleet")
    text = (tmp_path / "fleet" / FLEET_TEXT).read_text(encoding="utf-8")
    assert "\x1b" not in text and "\\x1b[2J\\x1b[31mred.mcap" in text
    rows = [r for r in text.splitlines()[2:] if not r.startswith(" ")]  # a bag's own lines are indented
    assert len(rows) == len(bags)  # one row per bag: no injected row
    assert rows[1].startswith("fake\\nfake.mcap")
    assert sum(r.startswith("fake") for r in text.splitlines()) == 1
    assert len(result.failed) == 1 and "FAILED" in rows[2] and "no such file" in rows[2]
    res = subprocess.run([str(CLI), "replay", *map(str, bags), "--out", str(tmp_path / "cli")],
                         capture_output=True, text=True, timeout=300, check=False)
    assert res.returncode == 1, res.stderr
    assert "\x1b" not in res.stdout and "\x1b" not in res.stderr
    assert "\\x1b[2J\\x1b[31mredgone.mcap: no such file" in res.stderr
    assert sum(line.startswith("fake") for line in res.stdout.splitlines()) == 1


def test_replay_summary_and_errors_escape_the_bag_name(tmp_path: Path) -> None:
    bag = _bag_named(tmp_path, ROW_NAME + ANSI_NAME)
    replay(bag, tmp_path / "out", {}, progress=False)
    text = (tmp_path / "out" / SUMMARY_TEXT).read_text(encoding="utf-8")
    first = text.splitlines()[0]
    assert first == "bag: " + printable(str(bag)) and "\x1b" not in text
    missing = tmp_path / (ANSI_NAME + ".mcap")
    res = subprocess.run([str(CLI), "replay", str(missing), "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 2 and "\x1b" not in res.stderr and "\\x1b[2J" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_the_cli_status_lines_escape_the_paths_they_name(tmp_path: Path) -> None:
    bag = _bag_named(tmp_path, ANSI_NAME)
    out = tmp_path / (ANSI_NAME + "out")
    res = subprocess.run([str(CLI), "replay", str(bag), "--out", str(out)], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    assert "\x1b" not in res.stdout + res.stderr
    assert f"wrote {printable(str(out))}/advisories.mcap" in res.stdout
    assert (out / "summary.json").is_file()  # the folder itself has the name asked for
