"""Atomic writers: the target is the old file or the new one, never half of one, never the input."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bha_advisor.bag.bags import BagWriter, read_all
from bha_advisor.io.atomic import (
    OutputError,
    atomic_dir,
    atomic_file,
    refuse_same_file,
    staged_path,
    write_bytes,
    write_text,
)
from bha_advisor.jobs.replay import replay
from bha_advisor.params.table import params_from_yaml

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
BAGS = REPO / "bags"


class BoomError(Exception):
    """Raised on purpose in the middle of a write."""


def _leftovers(d: Path) -> list[str]:
    return sorted(n for n in os.listdir(d) if n.startswith("."))


def test_atomic_file_replaces_on_success_and_keeps_the_old_file_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    write_text(target, "old")
    with pytest.raises(BoomError), atomic_file(target, "w") as fh:
        fh.write("new, half")
        raise BoomError
    assert target.read_text() == "old" and _leftovers(tmp_path) == []
    write_bytes(target, b"new")
    assert target.read_bytes() == b"new" and _leftovers(tmp_path) == []
    assert (target.stat().st_mode & 0o777) == 0o666 & ~_umask()  # as a plain open() would make it


def _umask() -> int:
    old = os.umask(0)
    os.umask(old)
    return old


def test_atomic_file_names_a_missing_directory_and_a_directory_target(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match=r"directory .*nowhere does not exist"):
        write_text(tmp_path / "nowhere" / "x.json", "x")
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputError, match="it is a directory"):
        write_text(tmp_path / "d", "x")


def test_refuse_same_file_sees_through_symlinks_and_hard_links(tmp_path: Path) -> None:
    src = tmp_path / "a.mcap"
    src.write_bytes(b"x")
    (tmp_path / "link.mcap").symlink_to(src)
    os.link(src, tmp_path / "hard.mcap")
    for out in (src, tmp_path / "link.mcap", tmp_path / "hard.mcap", tmp_path / "." / "a.mcap"):
        with pytest.raises(OutputError, match="refusing to overwrite"):
            refuse_same_file([src], out)
    refuse_same_file([src], tmp_path / "b.mcap")  # a different file is fine


def test_a_symlink_loop_or_a_nul_in_a_path_is_no_clash_and_no_crash(tmp_path: Path) -> None:
    """Neither can name a readable input: the check passes them to the writer, which names them."""
    src = tmp_path / "a.mcap"
    src.write_bytes(b"x")
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    refuse_same_file([src], loop)
    refuse_same_file([loop], src)
    refuse_same_file([src], "nul\0.mcap")
    with pytest.raises(OutputError, match="refusing to overwrite"):
        refuse_same_file([loop, src], tmp_path / "sub" / ".." / "a.mcap")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(hops=st.lists(st.sampled_from(["dot", "down-up", "dir-symlink"]), max_size=5),
       last=st.sampled_from(["name", "symlink", "hard-link"]), same=st.booleans())
def test_every_spelling_of_an_input_is_refused_as_an_output(tmp_path_factory: pytest.TempPathFactory,
                                                            hops: list[str], last: str, same: bool) -> None:
    """An output spelt through any chain of ``.``, ``sub/..`` and folder symlinks, ending in the
    name, a symlink or a hard link, is refused exactly when it reaches the input's file."""
    d = tmp_path_factory.mktemp("spell")
    src, other = d / "in.mcap", d / "other.mcap"
    src.write_bytes(b"input")
    other.write_bytes(b"input")  # equal bytes, another file: allowed
    (d / "sub").mkdir()
    spelled = d
    for k, hop in enumerate(hops):
        if hop == "dot":
            spelled = spelled / "."
        elif hop == "down-up":
            spelled = spelled / "sub" / ".."
        else:
            (d / f"dl{k}").symlink_to(d, target_is_directory=True)
            spelled = spelled / f"dl{k}"
    target = src if same else other
    if last == "symlink":
        (d / "link.mcap").symlink_to(target)
        spelled = spelled / "link.mcap"
    elif last == "hard-link":
        os.link(target, d / "hard.mcap")
        spelled = spelled / "hard.mcap"
    else:
        spelled = spelled / target.name
    if same:
        with pytest.raises(OutputError, match="refusing to overwrite"):
            refuse_same_file([src], spelled)
        with pytest.raises(OutputError, match="refusing to write it twice"):
            refuse_same_file([], src, spelled)
    else:
        refuse_same_file([src], spelled)
        refuse_same_file([], src, spelled)


def test_bag_writer_failure_leaves_the_existing_bag(tmp_path: Path) -> None:
    bag = tmp_path / "b.mcap"
    with BagWriter(bag) as w:
        w.write_raw("/t", "std_msgs/msg/String", b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00", 1)
    before = bag.read_bytes()
    with pytest.raises(BoomError), BagWriter(bag) as w:
        w.write_raw("/t", "std_msgs/msg/String", b"\x00\x01\x00\x00\x02\x00\x00\x00b\x00", 2)
        raise BoomError
    assert bag.read_bytes() == before and _leftovers(tmp_path) == []
    msgs, rep = read_all(bag)
    assert rep.complete and [m.log_time_ns for m in msgs] == [1]


def test_atomic_dir_swaps_own_folder_and_never_deletes_foreign_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    owned = ("a.bin", "summary.json")
    with atomic_dir(out, owned, commit_last="summary.json") as d:
        (d / "a.bin").write_bytes(b"1")
        (d / "summary.json").write_text("1")
    with pytest.raises(BoomError), atomic_dir(out, owned, commit_last="summary.json") as d:
        (d / "a.bin").write_bytes(b"2")
        raise BoomError
    assert (out / "a.bin").read_bytes() == b"1" and (out / "summary.json").read_text() == "1"
    assert _leftovers(tmp_path) == []
    (out / "mine.txt").write_text("keep me")  # a user's file in the output folder
    with atomic_dir(out, owned, commit_last="summary.json") as d:
        (d / "a.bin").write_bytes(b"3")
        (d / "summary.json").write_text("3")
    assert sorted(os.listdir(out)) == ["a.bin", "mine.txt", "summary.json"]
    assert (out / "mine.txt").read_text() == "keep me" and (out / "a.bin").read_bytes() == b"3"
    assert _leftovers(tmp_path) == []


def test_staged_path_renames_only_on_success(tmp_path: Path) -> None:
    target = tmp_path / "rec.rrd"
    target.write_bytes(b"old")
    with pytest.raises(BoomError), staged_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise BoomError
    assert target.read_bytes() == b"old" and _leftovers(tmp_path) == []
    with staged_path(target) as tmp:
        tmp.write_bytes(b"new")
    assert target.read_bytes() == b"new" and _leftovers(tmp_path) == []


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(steps=st.lists(st.tuples(st.binary(max_size=64), st.booleans(), st.integers(0, 64)),
                      min_size=1, max_size=8))
def test_generated_write_sequences_leave_the_last_success(tmp_path_factory: pytest.TempPathFactory,
                                                          steps: list[tuple[bytes, bool, int]]) -> None:
    """Any sequence of writes, some failing part-way: the file holds the last complete write."""
    d = tmp_path_factory.mktemp("seq")
    target = d / "f.bin"
    expect: bytes | None = None
    for data, fail, cut in steps:
        try:
            with atomic_file(target, "wb") as fh:
                fh.write(data[:cut] if fail else data)
                if fail:
                    raise BoomError
        except BoomError:
            pass
        else:
            expect = data
        assert (target.read_bytes() if target.exists() else None) == expect
        assert _leftovers(d) == []


def test_recover_onto_its_input_is_refused_and_the_input_kept(tmp_path: Path) -> None:
    bag = tmp_path / "x.mcap"
    bag.write_bytes((BAGS / "damaged.mcap").read_bytes())
    before = bag.read_bytes()
    for out in (bag, tmp_path / "." / "x.mcap"):
        res = subprocess.run([str(CLI), "recover", str(bag), "--out", str(out)], capture_output=True,
                             text=True, timeout=120, check=False)
        assert res.returncode == 2 and "refusing to overwrite" in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert bag.read_bytes() == before


class _FailingStream:
    """A progress stream that fails after some writes: a replay that breaks off halfway."""

    def __init__(self, writes_before_failure: int) -> None:
        self.left = writes_before_failure

    def write(self, text: str) -> int:
        self.left -= 1
        if self.left < 0:
            raise BoomError("the replay broke off")
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def test_a_replay_failing_halfway_leaves_the_previous_results(tmp_path: Path) -> None:
    out = tmp_path / "out"
    bag = BAGS / "volve_f9a_8in.mcap"
    replay(bag, out, params_from_yaml(BAGS / "volve_f9a_8in_params.yaml"), progress=False)
    before = {n: (out / n).read_bytes() for n in os.listdir(out)}
    assert set(before) == {"advisories.mcap", "metadata.yaml", "summary.json", "summary.txt"}
    with pytest.raises(BoomError):  # other parameters, and the run breaks off at its 6th progress line
        replay(bag, out, {}, progress=True, stream=_FailingStream(5))  # type: ignore[arg-type]
    assert {n: (out / n).read_bytes() for n in os.listdir(out)} == before
    assert _leftovers(tmp_path) == []
    with pytest.raises(OutputError, match="refusing to overwrite"):
        replay(out / "advisories.mcap", out, {})


def test_atomic_dir_gives_a_new_folder_a_plain_mode_and_keeps_the_mode_it_replaces(tmp_path: Path) -> None:
    out = tmp_path / "out"
    old = os.umask(0o022)
    try:
        with atomic_dir(out, ("a.bin",)) as d:  # created: as a plain mkdir would (not mkdtemp's 0700)
            (d / "a.bin").write_bytes(b"1")
        assert out.stat().st_mode & 0o777 == 0o755
        out.chmod(0o750)  # the user's choice for the folder
        with atomic_dir(out, ("a.bin",)) as d:  # swapped whole: the new folder takes that mode
            (d / "a.bin").write_bytes(b"2")
        assert out.stat().st_mode & 0o777 == 0o750 and (out / "a.bin").read_bytes() == b"2"
    finally:
        os.umask(old)
