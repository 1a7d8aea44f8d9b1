"""Temporaries a killed writer leaves (io/atomic.sweep_stale, sweep_stale_files): the next replay
into the folder, or the next write of the file, removes its own, unlocked ones, and nothing else;
real processes killed with SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from bha_advisor.io.atomic import (
    FILE_TMP_SUFFIX,
    LOCK_MARK,
    LOCK_NAME,
    _locked_dir,
    atomic_dir,
    staged_path,
    sweep_stale,
    sweep_stale_files,
    write_bytes,
    write_text,
)

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
BAG = REPO / "bags" / "volve_f9a_12in.mcap"
HOLDER = """
import sys
from pathlib import Path
from bha_advisor.io.atomic import _locked_dir
d, fd = _locked_dir(".out.", ".tmp", Path(sys.argv[1]))
print(d, flush=True)
sys.stdin.read()  # holds the lock until its stdin closes or it is killed
"""


def _hidden(folder: Path) -> list[str]:
    return sorted(n for n in os.listdir(folder) if n.startswith("."))


def _marked(folder: Path) -> bool:
    try:
        return (folder / LOCK_NAME).read_bytes() == LOCK_MARK
    except OSError:
        return False


def _wait(cond: object, timeout_s: float = 60.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():  # type: ignore[operator]
            return True
        time.sleep(0.01)
    return False


def test_a_replay_killed_with_sigkill_is_cleaned_up_by_the_next(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.Popen([str(CLI), "replay", str(BAG), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # Killed inside its work: once its temporary holds the marked lock file (a kill between
        # the folder's creation and the mark leaves a folder that cannot be told from a foreign one).
        assert _wait(lambda: any(_marked(tmp_path / n) for n in os.listdir(tmp_path) if n.startswith(".out."))
                     or proc.poll() is not None)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    left = _hidden(tmp_path)
    assert left and all(n.startswith(".out.") and n.endswith(".tmp") for n in left), left  # killed inside
    foreign = tmp_path / ".out.someone.tmp"  # the right shape, but not one of ours: no lock file
    foreign.mkdir()
    res = subprocess.run([str(CLI), "replay", str(BAG), "--out", str(out)], capture_output=True, text=True,
                         timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    assert _hidden(tmp_path) == [foreign.name]  # the killed run's temporary gone, the foreign one kept
    assert (out / "summary.json").is_file() and LOCK_NAME not in os.listdir(out)


def test_a_temporary_whose_writer_runs_is_kept_then_removed_once_it_is_killed(tmp_path: Path) -> None:
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None
        held = Path(holder.stdout.readline().strip())
        assert held.is_dir()
        assert sweep_stale(tmp_path / "out") == [] and held.is_dir()  # locked: a writer is at work
        holder.send_signal(signal.SIGKILL)
        holder.wait(30)
    finally:
        if holder.poll() is None:
            holder.kill()
    assert sweep_stale(tmp_path / "out") == [held] and not held.exists()


def test_only_our_names_and_our_mark_are_touched(tmp_path: Path) -> None:
    target = tmp_path / "out"
    kept = []
    for name in (".out.abc.tmp", ".out.abcdefgh.tmp.bak", ".other.abcdefgh.tmp", "out.abcdefgh.tmp"):
        d = tmp_path / name  # names that are not atomic_dir's for "out"
        d.mkdir()
        (d / LOCK_NAME).write_bytes(LOCK_MARK)
        kept.append(d)
    marked_wrongly = tmp_path / ".out.abcdefgh.tmp"  # our name, a lock file that is not ours
    marked_wrongly.mkdir()
    (marked_wrongly / LOCK_NAME).write_bytes(b"something else\n")
    kept.append(marked_wrongly)
    link = tmp_path / ".out.zzzzzzzz.tmp"  # a symlink of our name to a folder of ours: not followed
    real, fd = _locked_dir(".elsewhere.", ".tmp", tmp_path)
    os.close(fd)
    link.symlink_to(real)
    assert sweep_stale(target) == []
    assert all(d.is_dir() for d in kept) and real.is_dir() and link.is_symlink()


def test_an_interrupted_swap_puts_the_earlier_output_back(tmp_path: Path) -> None:
    target = tmp_path / "out"
    old, fd = _locked_dir(".out.old.", "", tmp_path)
    (old / "out").mkdir()
    (old / "out" / "summary.json").write_text("{}", encoding="utf-8")
    os.close(fd)  # the writer died between its two renames: target missing, the earlier output aside
    assert sweep_stale(target) == [old]
    assert (target / "summary.json").read_text(encoding="utf-8") == "{}" and not old.exists()


FILE_WRITER = """
import sys
from bha_advisor.io.atomic import AtomicFile
f = AtomicFile(sys.argv[1], "wb")
f.file.write(b"half of it")
f.file.flush()
print(f.partial, flush=True)
sys.stdin.read()  # writes on until its stdin closes or it is killed
"""


def _start_writer(target: Path) -> tuple[subprocess.Popen[str], Path]:
    proc = subprocess.Popen([sys.executable, "-c", FILE_WRITER, str(target)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    partial = Path(proc.stdout.readline().strip())
    assert partial.is_file(), partial
    return proc, partial


def _kill(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)


def test_a_file_writer_killed_with_sigkill_leaves_a_temporary_the_next_write_removes(tmp_path: Path) -> None:
    target = tmp_path / "x.mcap"
    target.write_bytes(b"the earlier output")
    proc, partial = _start_writer(target)
    try:
        assert partial.name.startswith(".x.mcap.") and partial.name.endswith(FILE_TMP_SUFFIX)
        write_bytes(target, b"another writer")  # while the first still runs: its temporary is kept
        assert partial.read_bytes() == b"half of it" and target.read_bytes() == b"another writer"
        _kill(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert partial.is_file()  # the kernel released the lock; nobody removed the file
    write_bytes(target, b"the next output")
    assert not partial.exists() and target.read_bytes() == b"the next output"
    assert sorted(os.listdir(tmp_path)) == ["x.mcap"]


def test_the_next_write_of_another_target_or_a_foreign_file_is_left_alone(tmp_path: Path) -> None:
    target = tmp_path / "x.mcap"
    other, other_partial = _start_writer(tmp_path / "y.mcap")
    _kill(other)  # a killed writer of another target: its temporary is not this target's to remove
    foreign = [tmp_path / n for n in (".x.mcap.abcdefgh.tmp",  # the shape of plain tempfile names
                                      ".x.mcap.abc.bha.tmp", ".x.mcap.abcdefgh.bha.tmp.bak",
                                      "x.mcap.abcdefgh.bha.tmp")]
    for f in foreign:
        f.write_bytes(b"someone else's")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.write_bytes(b"not ours to remove")
    link = tmp_path / ".x.mcap.zzzzzzzz.bha.tmp"  # our name, a symlink: not followed, not removed
    link.symlink_to(elsewhere)
    folder = tmp_path / ".x.mcap.qqqqqqqq.bha.tmp"  # our name, a folder
    folder.mkdir()
    assert sweep_stale_files(target) == []
    write_text(target, "mine")
    assert all(f.read_bytes() == b"someone else's" for f in foreign)
    assert other_partial.is_file() and link.is_symlink() and elsewhere.read_bytes() == b"not ours to remove"
    assert folder.is_dir() and target.read_text(encoding="utf-8") == "mine"


def test_a_staged_path_is_held_while_the_library_writes_and_swept_after_a_kill(tmp_path: Path) -> None:
    target = tmp_path / "view.rrd"
    with staged_path(target) as tmp:
        tmp.write_bytes(b"a library writing by path")
        assert sweep_stale_files(target) == [] and tmp.is_file()  # held by us
    assert target.read_bytes() == b"a library writing by path"
    proc, partial = _start_writer(target)
    _kill(proc)
    with staged_path(target) as tmp:
        assert not partial.exists()  # the killed writer's temporary went when this one was made
        tmp.write_bytes(b"again")
    assert sorted(os.listdir(tmp_path)) == ["view.rrd"]


DIR_WRITER = """
import sys
from pathlib import Path
from bha_advisor.io.atomic import atomic_dir
with atomic_dir(sys.argv[1], ["rec_0.mcap"], reclaim_killed=sys.argv[2] == "reclaim") as tmp:
    (tmp / "rec_0.mcap").write_bytes(b"hours of a rig's data")
    print(tmp, flush=True)
    sys.stdin.read()  # writes on until its stdin closes or it is killed
"""


def _killed_dir_writer(out: Path, mode: str) -> Path:
    proc = subprocess.Popen([sys.executable, "-c", DIR_WRITER, str(out), mode], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        tmp = Path(proc.stdout.readline().strip())
        assert (tmp / "rec_0.mcap").is_file()
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    return tmp


def test_a_killed_recording_is_kept_for_recovery_and_a_killed_replay_is_not(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    recording = _killed_dir_writer(out, "keep")  # what `record` writes: nothing can make it again
    replayed = _killed_dir_writer(out, "reclaim")  # what `replay` writes: made again by the next run
    with atomic_dir(out, ["rec_0.mcap"], reclaim_killed=True) as tmp:  # the next run into the folder
        (tmp / "rec_0.mcap").write_bytes(b"new")
    assert not replayed.exists()
    assert (recording / "rec_0.mcap").read_bytes() == b"hours of a rig's data"
    assert sweep_stale(out) == [] and (recording / "rec_0.mcap").is_file()
    with atomic_dir(out, ["rec_0.mcap"]) as tmp:  # another recording into the same folder
        (tmp / "rec_0.mcap").write_bytes(b"newer")
    assert (recording / "rec_0.mcap").read_bytes() == b"hours of a rig's data"
    assert (out / "rec_0.mcap").read_bytes() == b"newer"
