"""The command line under a careless user: one line on stderr, exit 2, never a traceback.

Real subprocesses of the installed console scripts for what only a process shows (broken
pipes, exit status, the node's --help), the in-process ``main`` for the generated cases.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.cli import _join_negative_values, build_parser, finite_json, main

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CLI = BIN / "bha-advisor"
BAG = REPO / "bags" / "volve_f9a_8in.mcap"


def run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(CLI), *args], capture_output=True, text=True, timeout=timeout, check=False)


def _one_line_error(res: subprocess.CompletedProcess[str], needle: str = "") -> None:
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bha-advisor: error: "), res.stderr
    assert needle in lines[0], (needle, lines[0])


def _strict(text: str) -> object:
    def refuse(name: str) -> object:
        raise AssertionError(f"non-JSON constant {name} printed")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize(("out", "needle"), [
    ("{tmp}/missing/dir/x.json", "does not exist"),
    ("{tmp}", "is a directory"),
    ("/proc/bha_advisor_case_study.json", "/proc"),
])
def test_unwritable_outputs_are_one_line_errors(tmp_path: Path, out: str, needle: str) -> None:
    _one_line_error(run("case-study", "--out", out.format(tmp=tmp_path)), needle)


def test_unwritable_replay_folder_and_recover_output(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    _one_line_error(run("replay", str(BAG), "--out", str(tmp_path / "afile")), "afile")
    _one_line_error(run("recover", str(BAG), "--out", "/proc/x.mcap"), "/proc")


def test_non_utf8_params_file(tmp_path: Path) -> None:
    bad = tmp_path / "p.yaml"
    bad.write_bytes(b"bha_advisor:\n  ros__parameters:\n    bit: {xi: \xff\xfe}\n")
    _one_line_error(run("replay", str(BAG), "--out", str(tmp_path / "o"), "--params", str(bad)))


def test_record_flush_period_must_be_positive() -> None:
    for bad in ("-1", "0"):
        _one_line_error(run("record", "--topics", "wob", "--out", "/tmp/never.mcap", "--flush-period", bad),
                        "--flush-period")
    assert not Path("/tmp/never.mcap").exists()


# -- inputs that would reach the generic OverflowError / RecursionError branches of cli.main ------------
# (exit 2 and one line, but naming neither the argument nor the file): each is refused by name.


def test_record_flush_period_beyond_the_timer_range_is_named() -> None:
    """--flush-period 1e300 is refused by name before rclpy's timer overflows on it (OverflowError)."""
    for bad in ("1e300", "1e10"):
        _one_line_error(run("record", "--topics", "wob", "--out", "/tmp/never.mcap", "--flush-period", bad),
                        f"--flush-period {float(bad):g}: must be a number of seconds in (0, 86400]")
    assert not Path("/tmp/never.mcap").exists()


@pytest.mark.parametrize(("content", "cause"), [
    ("[" * 100_000 + "]" * 100_000, "RecursionError"),  # json's decoder recurses once per level
    ('{"hindcast": 1' + "0" * 5000 + "}", "ValueError"),  # beyond Python's 4300-digit int conversion
])
def test_report_of_a_nested_or_huge_summary_says_so_in_the_report(tmp_path: Path, content: str,
                                                                   cause: str) -> None:
    """Like any corrupt summary.json (view/report.py): the report is written and names it."""
    folder = tmp_path / "replay"
    folder.mkdir()
    (folder / "summary.json").write_text(content)
    res = run("report", str(folder))
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    assert f"summary.json is unreadable ({cause}" in res.stderr, res.stderr
    page = (folder / "report" / "report.html").read_text(encoding="utf-8")
    assert f"summary.json is unreadable ({cause}" in page


def test_simulate_negative_seed_is_named(tmp_path: Path) -> None:
    """A negative seed is named, not left to numpy's ValueError ('expected non-negative integer')."""
    res = run("simulate", "--seed", "-1", "--out", str(tmp_path / "s.mcap"))
    _one_line_error(res, "seed = -1 is invalid")
    assert not (tmp_path / "s.mcap").exists()


def test_broken_pipe_is_one_line(tmp_path: Path) -> None:
    """``replay ... | head -1``: the reader is gone before the table is printed."""
    p = subprocess.Popen([str(CLI), "replay", str(BAG), "--out", str(tmp_path / "o")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()  # no reader left: the first write gets EPIPE
    err = p.stderr.read()
    assert p.wait(120) == 2, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert err.strip().splitlines()[-1] == "bha-advisor: error: output pipe closed (broken pipe)"


def test_negative_numbers_in_exponent_form_are_values() -> None:
    res = run("steer", "--wob-kn", "150", "--inclination-deg", "30", "--target-dls-deg-per-30m", "-1e-1",
              "--json")
    assert res.returncode == 0, res.stderr
    assert _strict(res.stdout)["target_dls_deg_per_30m"] == -0.1  # type: ignore[index]
    res = run("predict", "--wob-kn", "150", "--inclination-deg", "30", "--rss-force-kn", "-5e0", "--json")
    assert res.returncode == 0, res.stderr


def test_replay_json_is_strict_and_says_why_a_value_is_null(tmp_path: Path) -> None:
    res = run("replay", str(BAG), "--out", str(tmp_path / "o"), "--json")
    assert res.returncode == 0, res.stderr
    out = _strict(res.stdout)
    assert isinstance(out, dict)
    nulls = [r for r in out.get("reasons", []) if "printed as null" in r]
    assert "NaN" not in res.stdout and "Infinity" not in res.stdout
    for r in nulls:  # each names a field whose value is null
        path = r.split(" = ")[0]
        node: object = out
        for part in path.replace("[", ".[").split("."):
            node = node[int(part[1:-1])] if part.startswith("[") else node[part]  # type: ignore[index]
        assert node is None, path


def test_node_help_prints_usage_and_exits(tmp_path: Path) -> None:
    for flag in ("--help", "-h"):
        res = subprocess.run([str(BIN / "bha_advisor_node"), flag], capture_output=True, text=True,
                             timeout=30, check=False)
        assert res.returncode == 0, res.stderr
        assert res.stdout.startswith("usage: bha_advisor_node")
        for needle in ("advisor.max_stamp_lead_s", "WeightOnBit", "--params-file", "example"):
            assert needle in res.stdout


# -- generated -------------------------------------------------------------------------------

OPTION = st.sampled_from(["--target-dls-deg-per-30m", "--wob-kn", "--rss-force-kn"])


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-1e300, -1e-300) | st.floats(-1e6, -1e-6),
       style=st.sampled_from(["{:e}", "{:E}", "{!r}", "{:.3g}", "{:g}"]))
def test_generated_negative_values_parse_as_values(x: float, style: str) -> None:
    text = style.format(x)
    args = build_parser().parse_args(_join_negative_values(
        ["steer", "--wob-kn", "150", "--inclination-deg", "30", "--target-dls-deg-per-30m", text]))
    assert args.target_dls_deg_per_30m == float(text)


JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=4), kids, max_size=4),
    max_leaves=20,
)


def _nonfinite(v: object) -> int:
    if isinstance(v, float):
        return int(not math.isfinite(v))
    if isinstance(v, dict):
        return sum(_nonfinite(x) for x in v.values())
    if isinstance(v, list):
        return sum(_nonfinite(x) for x in v)
    return 0


@settings(max_examples=300, deadline=None)
@given(doc=st.dictionaries(st.text(max_size=4).filter(lambda k: k != "reasons"), JSONISH, max_size=5))
def test_generated_json_is_strict_with_a_reason_per_null(doc: dict[str, object]) -> None:
    out = _strict(finite_json(doc))
    n = _nonfinite(doc)
    assert isinstance(out, dict)
    notes = [r for r in out.get("reasons", []) if "printed as null" in r]
    assert len(notes) == min(n, 20) + (1 if n > 20 else 0)


PARAMS_DOCS = st.binary(max_size=200) | st.text(max_size=200).map(
    lambda t: t.encode("utf-8", "surrogatepass"))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=PARAMS_DOCS)
def test_generated_params_files_never_raise(tmp_path_factory: pytest.TempPathFactory, data: bytes,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path_factory.mktemp("p")
    (d / "p.yaml").write_bytes(data)
    status = main(["replay", str(BAG), "--out", str(d / "o"), "--params", str(d / "p.yaml")])
    err = capsys.readouterr().err
    assert status in (0, 2)
    if status == 2:
        assert err.count("\n") == 1 and err.startswith("bha-advisor: error: ") and "Traceback" not in err


def test_record_with_a_mistyped_topic_leaves_the_existing_bag(tmp_path: Path) -> None:
    """A record that fails (no publisher of the topic) leaves the existing bag byte for byte."""
    out = tmp_path / "existing.mcap"
    out.write_bytes(BAG.read_bytes())
    res = run("record", "--topics", "no_such_topic_here", "--out", str(out), timeout=60)
    _one_line_error(res, "no publisher of /no_such_topic_here")
    assert out.read_bytes() == BAG.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.mcap"]  # no temporary left
