"""What each command reads and writes: no output lands on an input, and no input blocks the command.

Every writing command is tried with its output spelt three ways onto one of its inputs (a
relative path through ``..``, a symlink, a hard link): exit 2, one line naming the paths, and
the input byte for byte as it was. The in-process ``main`` runs the matrix; real subprocesses
of the console script check what only a process shows.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from bha_advisor.bag.bags import BagReadReport, read_messages
from bha_advisor.bag.bulk import read_input_columns
from bha_advisor.cli import COMMAND_FILES, HANDLERS, main
from bha_advisor.errors import BhaAdvisorError
from bha_advisor.jobs.fleet import BagJob, replay_one
from bha_advisor.params.safeyaml import read_yaml
from bha_advisor.params.table import params_from_yaml, read_params_file
from bha_advisor.rig.wits_map import load_map

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
BAGS = REPO / "bags"
BAG = BAGS / "volve_f9a_8in.mcap"
BAG_12 = BAGS / "volve_f9a_12in.mcap"
PARAMS = BAGS / "volve_f9a_8in_params.yaml"
LOG_MAP = BAGS / "volve_usrop_map.yaml"
OUT = "{OUT}"  # where a command line takes the output spelt onto the input
SPELLINGS = ("relative", "symlink", "hardlink")
SUBPROCESS_TIMEOUT_S = 120.0  # generous: the check is that the command returns, not how fast


@dataclass(frozen=True)
class Clash:
    """A command line whose output (``OUT``) is made to land on the input ``V``.

    ``inside`` is None when the output is a file (or a folder given as the input file itself);
    otherwise the output is a folder and ``V`` is the file the command writes there as ``inside``.
    """

    source: Path  # the content of the input V
    name: str  # V's file name
    argv: Callable[[str, Path], list[str]]  # (V, scratch folder) -> the command line
    inside: str | None = None


CLASHES: dict[str, Clash] = {
    "calibrate BAG": Clash(BAG, "w.mcap", lambda v, t: ["calibrate", v, "--out", OUT]),
    "calibrate --params": Clash(PARAMS, "p.yaml", lambda v, t: ["calibrate", str(BAG), "--params", v,
                                                                "--out", OUT]),
    "import --surveys": Clash(PARAMS, "s.csv", lambda v, t: ["import", "--surveys", v, "--log", str(PARAMS),
                                                              "--log-map", str(LOG_MAP), "--out", OUT]),
    "import --log": Clash(PARAMS, "l.csv", lambda v, t: ["import", "--surveys", str(PARAMS), "--log", v,
                                                          "--log-map", str(LOG_MAP), "--out", OUT]),
    "import --log-map": Clash(LOG_MAP, "m.yaml", lambda v, t: ["import", "--surveys", str(PARAMS), "--log",
                                                                str(PARAMS), "--log-map", v, "--out", OUT]),
    "import --params": Clash(PARAMS, "p.yaml", lambda v, t: ["import", "--surveys", str(PARAMS), "--log",
                                                              str(PARAMS), "--params", v, "--out", OUT]),
    "recover": Clash(BAG, "w.mcap", lambda v, t: ["recover", v, "--out", OUT]),
    "simulate --out": Clash(PARAMS, "p.yaml", lambda v, t: ["simulate", "--params", v, "--out", OUT]),
    "simulate --truth": Clash(PARAMS, "p.yaml", lambda v, t: ["simulate", "--params", v, "--out",
                                                               str(t / "s.mcap"), "--truth", OUT]),
    "case-study": Clash(PARAMS, "p.yaml", lambda v, t: ["case-study", "--config", v, "--out", OUT]),
    "replay --rerun": Clash(BAG, "w.mcap", lambda v, t: ["replay", v, "--out", str(t / "o"),
                                                          "--rerun", OUT]),
    "replay BAG": Clash(BAG, "w.mcap", lambda v, t: ["replay", v, "--out", OUT], inside="advisories.mcap"),
    "replay --params": Clash(PARAMS, "p.yaml", lambda v, t: ["replay", str(BAG), "--params", v,
                                                              "--out", OUT], inside="summary.json"),
    "replay --calibration-state": Clash(PARAMS, "s.yaml", lambda v, t: [
        "replay", str(BAG), "--calibration-state", v, "--out", OUT], inside="summary.txt"),
    "replay, fleet summary": Clash(PARAMS, "p.yaml", lambda v, t: [
        "replay", str(BAG), str(BAG_12), "--params", v, "--out", OUT], inside="fleet_summary.json"),
    "replay, fleet bag folder": Clash(PARAMS, "p.yaml", lambda v, t: [
        "replay", str(BAG), str(BAG_12), "--params", v, "--out", OUT], inside="volve_f9a_12in/summary.json"),
    "report": Clash(PARAMS, "summary.json", lambda v, t: ["report", str(Path(v).parent), "--out", OUT]),
}


def _arrange(tmp: Path, clash: Clash, spelling: str) -> tuple[Path, str, Path]:
    """Lay out the input and spell the output; returns (V, the output as given, cwd)."""
    (tmp / "sub").mkdir()
    if clash.inside is None:
        v = tmp / "in" / clash.name
        v.parent.mkdir()
        shutil.copyfile(clash.source, v)
        if spelling == "relative":
            return v, f"sub/../in/{clash.name}", tmp
        alias = tmp / f"alias{v.suffix}"
        if spelling == "symlink":
            alias.symlink_to(v)
        else:
            os.link(v, alias)
        return v, str(alias), tmp
    folder = tmp / "F"
    target = folder / clash.inside
    target.parent.mkdir(parents=True)
    if spelling == "hardlink":  # the input elsewhere, the file the command would write a hard link of it
        v = tmp / "in" / clash.name
        v.parent.mkdir()
        shutil.copyfile(clash.source, v)
        os.link(v, target)
        return v, str(folder), tmp
    shutil.copyfile(clash.source, target)
    if spelling == "relative":
        return target, "sub/../F", tmp
    (tmp / "Flink").symlink_to(folder, target_is_directory=True)
    return target, str(tmp / "Flink"), tmp


@pytest.mark.parametrize("spelling", SPELLINGS)
@pytest.mark.parametrize("case", sorted(CLASHES))
def test_an_output_onto_an_input_is_refused_and_the_input_kept(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        case: str, spelling: str) -> None:
    clash = CLASHES[case]
    v, out, cwd = _arrange(tmp_path, clash, spelling)
    before = v.read_bytes()
    argv = [out if a == OUT else a for a in clash.argv(str(v), tmp_path)]
    monkeypatch.chdir(cwd)
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, (status, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bha-advisor: error: "), err
    assert "refusing to overwrite it" in lines[0] and out in lines[0], lines[0]
    assert v.read_bytes() == before
    assert sorted(p.name for p in tmp_path.rglob("*") if p.name.endswith(".tmp")) == []


@pytest.mark.parametrize("spelling", SPELLINGS)
def test_two_outputs_onto_one_file_are_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str], spelling: str) -> None:
    first = tmp_path / "in" / "s.mcap"
    first.parent.mkdir()
    first.write_bytes(b"an earlier bag the user keeps")
    (tmp_path / "sub").mkdir()
    alias = {"relative": "sub/../in/s.mcap", "symlink": str(tmp_path / "a.mcap"),
             "hardlink": str(tmp_path / "a.mcap")}[spelling]
    if spelling == "symlink":
        (tmp_path / "a.mcap").symlink_to(first)
    elif spelling == "hardlink":
        os.link(first, tmp_path / "a.mcap")
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--out", str(first), "--truth", alias]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "refusing to write it twice" in err and alias in err, err
    assert first.read_bytes() == b"an earlier bag the user keeps"


def test_every_command_declares_what_it_reads_and_writes() -> None:
    assert set(COMMAND_FILES) == set(HANDLERS)


def test_the_shipped_configuration_is_an_input_of_commands_that_read_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """No --params: the shipped parameter file is read, so it may not be the output either."""
    shipped = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
    before = shipped.read_bytes()
    alias = tmp_path / "p.yaml"
    alias.symlink_to(shipped)
    assert main(["calibrate", str(BAG), "--out", str(alias)]) == 2
    assert main(["simulate", "--out", str(alias)]) == 2
    assert "refusing to overwrite it" in capsys.readouterr().err
    assert shipped.read_bytes() == before


def test_an_output_beside_the_input_is_written(tmp_path: Path) -> None:
    """The rule refuses only a clash: a state written beside the bag is written."""
    bag = tmp_path / "w.mcap"
    shutil.copyfile(BAG, bag)
    res = subprocess.run([str(CLI), "calibrate", str(bag), "--params", str(PARAMS), "--out",
                          str(tmp_path / "w_state.yaml")], capture_output=True, text=True,
                         timeout=SUBPROCESS_TIMEOUT_S, check=False)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "w_state.yaml").stat().st_size > 0 and bag.read_bytes() == BAG.read_bytes()


@pytest.mark.parametrize("spelling", SPELLINGS)
def test_calibrate_onto_its_bag_as_a_process(tmp_path: Path, spelling: str) -> None:
    """``calibrate BAG --out BAG``, the console script: exit 2, one line, the bag unchanged."""
    v, out, cwd = _arrange(tmp_path, CLASHES["calibrate BAG"], spelling)
    res = subprocess.run([str(CLI), "calibrate", str(v), "--out", out], capture_output=True, text=True,
                         cwd=cwd, timeout=SUBPROCESS_TIMEOUT_S, check=False)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and out in res.stderr
    assert v.read_bytes() == BAG.read_bytes()


# -- a FIFO (or another special file) as an input: a named error, never a wait ------------------

def _fifo(tmp: Path, name: str) -> Path:
    p = tmp / name
    os.mkfifo(p)  # no writer: a plain open() for reading would block for ever
    return p


FIFO_INPUTS: dict[str, tuple[str, Callable[[Path, Path], list[str]]]] = {
    # name: (the FIFO's file name, (fifo, scratch) -> command line)
    "replay BAG": ("w.mcap", lambda f, t: ["replay", str(f), "--out", str(t / "o")]),
    "replay --params": ("p.yaml", lambda f, t: ["replay", str(BAG), "--params", str(f),
                                                "--out", str(t / "o")]),
    "calibrate BAG": ("w.mcap", lambda f, t: ["calibrate", str(f), "--out", str(t / "s.yaml")]),
    "calibrate --params": ("p.yaml", lambda f, t: ["calibrate", str(BAG), "--params", str(f),
                                                   "--out", str(t / "s.yaml")]),
    "play BAG": ("w.mcap", lambda f, t: ["play", str(f), "--wait-subscribers", "0"]),
    "recover BAG": ("w.mcap", lambda f, t: ["recover", str(f), "--out", str(t / "r.mcap")]),
    "wits-serve BAG": ("w.mcap", lambda f, t: ["wits-serve", str(f), "--port", "0"]),
    "wits-serve --map": ("m.yaml", lambda f, t: ["wits-serve", str(BAG), "--map", str(f), "--port", "0"]),
    "wits-serve --params": ("p.yaml", lambda f, t: ["wits-serve", str(BAG), "--params", str(f),
                                                    "--port", "0"]),
    "simulate --params": ("p.yaml", lambda f, t: ["simulate", "--params", str(f),
                                                  "--out", str(t / "s.mcap")]),
    "case-study --config": ("p.yaml", lambda f, t: ["case-study", "--config", str(f)]),
    "predict --config": ("p.yaml", lambda f, t: ["predict", "--config", str(f), "--wob-kn", "100",
                                                 "--inclination-deg", "20", "--rss-force-kn", "1"]),
    "steer --config": ("p.yaml", lambda f, t: ["steer", "--config", str(f), "--wob-kn", "100",
                                               "--inclination-deg", "20", "--target-dls-deg-per-30m", "1"]),
    "import --params": ("p.yaml", lambda f, t: ["import", "--surveys", str(PARAMS), "--log", str(PARAMS),
                                                "--params", str(f), "--out", str(t / "i.mcap")]),
}


def _run_cli(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "ROS_LOG_DIR": str(cwd / "roslog")}
    return subprocess.run([str(CLI), *argv], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=SUBPROCESS_TIMEOUT_S, check=False)


@pytest.mark.parametrize("case", sorted(FIFO_INPUTS))
def test_a_fifo_as_input_is_a_named_error_not_a_hang(tmp_path: Path, case: str) -> None:
    name, argv = FIFO_INPUTS[case]
    fifo = _fifo(tmp_path, name)
    res = _run_cli(argv(fifo, tmp_path), tmp_path)  # a regression blocks: the timeout fails the test
    assert res.returncode == 2 and "Traceback" not in res.stderr, (res.returncode, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bha-advisor: error: "), res.stderr
    assert str(fifo) in lines[0] and "FIFO" in lines[0], lines[0]


def test_a_fifo_in_a_fleet_fails_that_bag_by_name(tmp_path: Path) -> None:
    """The fleet replays the other bags and names the FIFO in its table; exit 1 (a bag failed)."""
    fifo = _fifo(tmp_path, "w.mcap")
    res = _run_cli(["replay", str(fifo), str(BAG), "--params", str(PARAMS), "--out", str(tmp_path / "o")],
                   tmp_path)
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    assert f"{fifo}: is a FIFO" in res.stderr, res.stderr
    assert (tmp_path / "o" / "volve_f9a_8in" / "summary.json").is_file()


@pytest.mark.parametrize("special", ["directory", "/dev/null"])
def test_other_special_files_as_a_bag_are_named(tmp_path: Path, special: str) -> None:
    path = str(tmp_path) if special == "directory" else special
    for argv in (["recover", path, "--out", str(tmp_path / "r.mcap")],
                 ["calibrate", str(BAG), "--params", path, "--out", str(tmp_path / "s.yaml")]):
        res = _run_cli(argv, tmp_path)
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert path in res.stderr and ("directory" in res.stderr or "character device" in res.stderr)


def test_a_fifo_as_the_bags_own_params_file_is_named(tmp_path: Path) -> None:
    """``<stem>_params.yaml`` beside the bag is its parameter file: a FIFO there is refused, not skipped."""
    bag = tmp_path / "w.mcap"
    shutil.copyfile(BAG, bag)
    fifo = _fifo(tmp_path, "w_params.yaml")
    res = _run_cli(["replay", str(bag), "--out", str(tmp_path / "o")], tmp_path)
    assert res.returncode == 2 and str(fifo) in res.stderr and "FIFO" in res.stderr, res.stderr
    assert not (tmp_path / "o").exists()


READERS: dict[str, Callable[[Path], object]] = {
    "read_yaml": read_yaml,
    "params_from_yaml": params_from_yaml,
    "read_params_file": read_params_file,
    "load_map": load_map,
    "read_messages": lambda p: list(read_messages(p)),
    "read_input_columns": lambda p: read_input_columns(p, BagReadReport(str(p))),
}
READER_DEADLINE_S = 60.0  # generous: a reader that waits on the FIFO is unblocked after this and fails
KINDS = ("fifo", "symlink to a fifo", "directory", "socket", "character device")


def _special(tmp: Path, kind: str) -> Path:
    if kind == "character device":
        return Path("/dev/null")
    p = tmp / "special"
    if kind == "directory":
        p.mkdir()
    elif kind == "socket":
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.bind(str(p))  # the socket file stays after the close
    else:
        fifo = tmp / "pipe" if kind == "symlink to a fifo" else p
        os.mkfifo(fifo)
        if fifo != p:
            p.symlink_to(fifo)
    return p


def _call_unblocked(fn: Callable[[Path], object], path: Path) -> BaseException | None:
    """``fn(path)`` in a thread; if it is still running at the deadline it is waiting on the FIFO:
    a writer is opened to release it (so the test fails instead of hanging) and None returned."""
    outcome: list[BaseException | None] = []

    def call() -> None:
        try:
            fn(path)
        except BaseException as exc:  # the named error is the expected outcome
            outcome.append(exc)
        else:
            outcome.append(None)

    t = threading.Thread(target=call, daemon=True)
    t.start()
    t.join(READER_DEADLINE_S)
    if t.is_alive():
        os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))  # EOF for the blocked reader
        t.join(READER_DEADLINE_S)
        return None
    return outcome[0]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("reader", sorted(READERS))
def test_every_reader_refuses_a_special_file_by_name(tmp_path: Path, reader: str, kind: str) -> None:
    path = _special(tmp_path, kind)
    exc = _call_unblocked(READERS[reader], path)
    assert isinstance(exc, BhaAdvisorError), f"{reader} on a {kind}: {exc!r} (None: it waited)"
    assert str(path) in str(exc) and "not a regular file" in str(exc), str(exc)


@pytest.mark.parametrize("kind", KINDS)
def test_the_fleet_names_a_special_file_as_a_bag(tmp_path: Path, kind: str) -> None:
    path = _special(tmp_path, kind)
    outcome = replay_one(BagJob(str(path), str(tmp_path / "o"), None))
    assert not outcome.ok and outcome.error is not None and str(path) in outcome.error
    assert "not a regular file" in outcome.error, outcome.error
