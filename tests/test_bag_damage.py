"""Damaged and crafted bags: a warning with the offset and a partial read, never another exception.

Real MCAP files throughout: the bundled bags cut and flipped, and crafted bags written with
the mcap library's own public Writer (so the records are exactly what a hostile producer
could put in a file).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import IO, Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from bha_advisor.bag.bags import (
    BagError,
    BagReadReport,
    encode,
    read_all,
    read_messages,
    recover,
    schema_text,
)
from bha_advisor.jobs.replay import load_inputs, replay
from bha_advisor.msgs.messages import SURVEY_TYPE, WOB_TYPE
from bha_advisor.ros.live import message_class

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
CLI = Path(sys.executable).with_name("bha-advisor")
BUNDLED = ("synthetic.mcap", "volve_f9a_12in.mcap", "volve_f9a_8in.mcap", "damaged.mcap")
REPRODUCERS = (28, 109773, 148758, 242763, 278659)  # `head -c N bags/synthetic.mcap`
SETTINGS = settings(max_examples=25, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


class _Counting:
    def __init__(self, fh: IO[bytes]) -> None:
        self.fh, self.count = fh, 0

    def read(self, n: int = -1) -> bytes:
        data = self.fh.read(n)
        self.count += len(data)
        return data


def _record_spans(data: bytes) -> dict[int, int]:
    """{start: end} byte offsets of every top-level record of an intact bag (mcap's own reader)."""
    import io

    c = _Counting(io.BytesIO(data))
    spans: dict[int, int] = {}
    records = StreamReader(c, emit_chunks=True).records  # type: ignore[arg-type]
    start = c.count
    for _ in records:
        spans[start] = c.count
        start = c.count
    return spans


_ORIGINALS: dict[str, tuple[bytes, list[Any], dict[int, int]]] = {}


def _original(name: str) -> tuple[bytes, list[Any], dict[int, int]]:
    if name not in _ORIGINALS:
        data = (BAGS / name).read_bytes()
        msgs, _ = read_all(BAGS / name)
        _ORIGINALS[name] = (data, msgs, _record_spans(data) if name != "damaged.mcap" else {})
    return _ORIGINALS[name]


def _damage(data: bytes, cut: int, flips: list[tuple[int, int]]) -> tuple[bytes, int]:
    """The bytes cut at ``cut`` with ``flips`` (position, xor mask) applied; first damaged byte."""
    b = bytearray(data[:cut])
    first = cut if cut < len(data) else len(data)
    for pos, mask in flips:
        if pos < len(b):
            b[pos] ^= mask
    for pos, _ in flips:
        if pos < len(b) and b[pos] != data[pos]:  # two flips of one byte may cancel
            first = min(first, pos)
    return bytes(b), first


def _check_prefix(name: str, msgs: list[Any], first_damaged: int) -> None:
    """Every message whose record ends before the first damaged byte was read, unchanged."""
    _, good, spans = _original(name)
    safe = [m for m in good if spans[m.offset] <= first_damaged]
    assert [m.data for m in msgs[: len(safe)]] == [m.data for m in safe]
    known = {(m.offset, m.data) for m in good}
    later = [m for m in msgs[len(safe):] if (m.offset, m.data) not in known]
    assert not later, "a message read past the damage is not one of the bag's own"


@pytest.mark.parametrize("n", REPRODUCERS)
def test_issue_reproducers_warn_and_read_what_is_there(tmp_path: Path, n: int) -> None:
    data, _, _ = _original("synthetic.mcap")
    cut = tmp_path / "t.mcap"
    cut.write_bytes(data[:n])
    rep = BagReadReport(str(cut))
    msgs = list(read_messages(cut, rep))
    assert rep.damage is not None and not rep.complete and 8 <= rep.damage.offset <= n
    assert "t.mcap" in str(rep.damage) and str(rep.damage.offset) in str(rep.damage)
    _check_prefix("synthetic.mcap", msgs, n)
    fixed = tmp_path / "fixed.mcap"
    rec = recover(cut, fixed)
    again, rep2 = read_all(fixed)
    assert rep2.complete and rec.messages == len(msgs) == len(again)


def test_issue_reproducer_through_the_cli(tmp_path: Path) -> None:
    cut = tmp_path / "t.mcap"
    cut.write_bytes((BAGS / "synthetic.mcap").read_bytes()[:109773])
    for cmd in (["replay", str(cut), "--out", str(tmp_path / "o")],
                ["recover", str(cut), "--out", str(tmp_path / "r.mcap")]):
        res = subprocess.run([str(CLI), *cmd], capture_output=True, text=True, timeout=120, check=False)
        assert res.returncode == 0, res.stderr
        assert "Traceback" not in res.stderr
        assert "unreadable from byte offset" in res.stderr + res.stdout


@SETTINGS
@given(name=st.sampled_from(BUNDLED[:3]), cut_frac=st.floats(0.0, 1.0),
       flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=3))
def test_generated_cuts_and_flips_read_and_recover(tmp_path_factory: pytest.TempPathFactory, name: str,
                                                   cut_frac: float, flips: list[tuple[float, int]]) -> None:
    """Random truncation and byte flips of each bundled bag: a warning or success, never a raise."""
    data, _, _ = _original(name)
    cut = max(8, int(cut_frac * len(data)))
    bad, first = _damage(data, cut, [(int(f * len(data)), m) for f, m in flips])
    d = tmp_path_factory.mktemp("cut")
    path = d / "bad.mcap"
    path.write_bytes(bad)
    rep = BagReadReport(str(path))
    if first < 8:  # the magic itself: not recognisable as MCAP, a clean BagError
        with pytest.raises(BagError, match="not an MCAP file"):
            list(read_messages(path, rep))
        with pytest.raises(BagError, match="not an MCAP file"):
            recover(path, d / "fixed.mcap")
        assert not (d / "fixed.mcap").exists()
        return
    msgs = list(read_messages(path, rep))
    if rep.complete:  # possible only if the damage hit bytes no reader needs (a message index)
        assert [m.data for m in msgs] == [m.data for m in _original(name)[1]]
    _check_prefix(name, msgs, first)
    rec = recover(path, d / "fixed.mcap")
    again, rep2 = read_all(d / "fixed.mcap")
    assert rep2.complete and len(again) == rec.messages <= len(msgs)
    rep3 = BagReadReport(str(path))
    load_inputs(path, rep3)  # the replay's decode path: no exception
    assert rep3.messages == len(msgs)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut_frac=st.floats(0.05, 1.0), flip=st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)))
def test_generated_damage_full_replay(tmp_path_factory: pytest.TempPathFactory, cut_frac: float,
                                      flip: tuple[float, int]) -> None:
    data, _, _ = _original("volve_f9a_8in.mcap")
    bad, _ = _damage(data, int(cut_frac * len(data)), [(max(8, int(flip[0] * len(data))), flip[1])])
    d = tmp_path_factory.mktemp("rp")
    (d / "bad.mcap").write_bytes(bad)
    res = replay(d / "bad.mcap", d / "out", {}, progress=False)
    assert (d / "out" / "summary.json").is_file()
    assert res.damage is None or "unreadable from byte offset" in res.damage


# -- crafted records -------------------------------------------------------------------------

GOOD_WOB = {"header": {"stamp": {"sec": 100, "nanosec": 0}, "frame_id": ""}, "wob_n": 1.5e5,
            "bit_depth_m": 1000.0}
GOOD_SURVEY = {"header": {"stamp": {"sec": 100, "nanosec": 5}, "frame_id": ""}, "md_m": 990.0,
               "inclination_rad": 0.5, "azimuth_rad": 1.0}


def _huge_string_payload() -> bytes:
    good = encode(WOB_TYPE, GOOD_WOB)
    # header.frame_id length (after the 4-byte encapsulation and the 8-byte stamp) claims 4 GB
    return good[:12] + (0xFFFFFFF0).to_bytes(4, "little") + good[16:]


CRAFTED: dict[str, tuple[str, str, bytes, str, bytes]] = {
    # kind: (schema name, schema encoding, schema text, message encoding, payload)
    "garbage schema": (WOB_TYPE, "ros2msg", b"\x00\xff garbage [[[ ===", "cdr", b""),
    "empty schema": (WOB_TYPE, "ros2msg", b"", "cdr", b""),
    "wrong schema": (WOB_TYPE, "ros2msg", schema_text(SURVEY_TYPE).encode() + b"\nstring[] extra\n", "cdr",
                     b""),
    "short payload": (WOB_TYPE, "ros2msg", schema_text(WOB_TYPE).encode(), "cdr", b"\x00\x01\x00"),
    "random payload": (WOB_TYPE, "ros2msg", schema_text(WOB_TYPE).encode(), "cdr", bytes(range(7, 200, 3))),
    "clobbered payload": (WOB_TYPE, "ros2msg", schema_text(WOB_TYPE).encode(), "cdr",
                          b"\xff" * len(encode(WOB_TYPE, GOOD_WOB))),
    "huge string": (WOB_TYPE, "ros2msg", schema_text(WOB_TYPE).encode(), "cdr", _huge_string_payload()),
    "json encoding": (WOB_TYPE, "ros2msg", schema_text(WOB_TYPE).encode(), "json", b"{}"),
    "idl schema": (WOB_TYPE, "ros2idl", schema_text(WOB_TYPE).encode(), "cdr", b""),
    "bare type name": ("WeightOnBit", "ros2msg", schema_text(WOB_TYPE).encode(), "cdr", b""),
    "pkg/Name": ("bha_advisor_msgs/WeightOnBit", "ros2msg", schema_text(WOB_TYPE).encode(), "cdr", b""),
    "no schema": ("", "", b"", "cdr", b""),
    "unknown schema id": ("", "", b"", "cdr", b""),
    "unknown channel": ("", "", b"", "cdr", b""),
}


def _write_crafted(path: Path, kinds: list[str], *,
                   compression: CompressionType = CompressionType.ZSTD) -> int:
    """A bag: a good WOB and survey, then one crafted message per kind, then good ones again.

    Returns the number of good messages.
    """
    with open(path, "wb") as fh:
        w = McapWriter(fh, compression=compression)
        w.start(profile="ros2", library="crafted")
        sid_w = w.register_schema(WOB_TYPE, "ros2msg", schema_text(WOB_TYPE).encode())
        sid_s = w.register_schema(SURVEY_TYPE, "ros2msg", schema_text(SURVEY_TYPE).encode())
        cw = w.register_channel("/wob", "cdr", sid_w)
        cs = w.register_channel("/survey", "cdr", sid_s)
        good = 0

        def goods(t: int) -> None:
            nonlocal good
            w.add_message(cw, log_time=t, data=encode(WOB_TYPE, GOOD_WOB), publish_time=t)
            w.add_message(cs, log_time=t + 1, data=encode(SURVEY_TYPE, GOOD_SURVEY), publish_time=t + 1)
            good += 2

        goods(1)
        for k, kind in enumerate(kinds):
            name, senc, text, menc, payload = CRAFTED[kind]
            payload = payload or encode(WOB_TYPE, GOOD_WOB)
            topic = f"/crafted_{k}"
            if kind == "no schema":
                cid = w.register_channel(topic, "cdr", 0)
            elif kind == "unknown schema id":
                cid = w.register_channel(topic, "cdr", 999)
            elif kind == "unknown channel":
                cid = 4242
            else:
                cid = w.register_channel(topic, menc, w.register_schema(name, senc, text))
            w.add_message(cid, log_time=10 + k, data=payload, publish_time=10 + k)
        goods(1000)
        w.finish()
    return good


def _good_count(path: Path) -> tuple[int, BagReadReport]:
    rep = BagReadReport(str(path))
    samples, _ = load_inputs(path, rep)
    return len(samples), rep


@pytest.mark.parametrize("kind", sorted(CRAFTED))
def test_each_crafted_record_is_skipped_with_topic_and_offset(tmp_path: Path, kind: str) -> None:
    bag = tmp_path / "c.mcap"
    good = _write_crafted(bag, [kind])
    n, rep = _good_count(bag)
    assert n == good  # every good message of the replay's input types got through
    assert rep.skipped == 1, rep.warnings()
    (w,) = rep.skipped_examples
    assert w.offset > 0 and w.topic in ("/crafted_0", "<channel 4242>"), w
    line = str(w)
    assert "c.mcap" in line and str(w.offset) in line and w.topic in line
    res = replay(bag, tmp_path / "out", {}, progress=False)
    assert res.skipped == 1 and any(w.topic in x for x in res.warnings)
    rec = recover(bag, tmp_path / "fixed.mcap")
    again, rep2 = read_all(tmp_path / "fixed.mcap")
    assert rep2.complete and rec.skipped == 1 and len(again) == good


@SETTINGS
@given(kinds=st.lists(st.sampled_from(sorted(CRAFTED)), max_size=12),
       compression=st.sampled_from([CompressionType.ZSTD, CompressionType.NONE]))
def test_generated_crafted_mixes(tmp_path_factory: pytest.TempPathFactory, kinds: list[str],
                                 compression: CompressionType) -> None:
    d = tmp_path_factory.mktemp("mix")
    bag = d / "c.mcap"
    good = _write_crafted(bag, kinds, compression=compression)
    n, rep = _good_count(bag)
    assert n == good and rep.skipped == len(kinds) and rep.damage is None
    rec = recover(bag, d / "fixed.mcap")
    again, _ = read_all(d / "fixed.mcap")
    assert len(again) == good == rec.messages


def test_summary_counts_skipped_messages(tmp_path: Path) -> None:
    bag = tmp_path / "c.mcap"
    _write_crafted(bag, ["huge string", "json encoding", "unknown channel"])
    res = replay(bag, tmp_path / "out", {}, progress=False)
    import json

    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["skipped_messages"] == 3 == res.skipped
    assert len(summary["warnings"]) == 3 and all("byte offset" in w for w in summary["warnings"])


# -- play imports only known message packages ------------------------------------------------

@pytest.mark.parametrize("name", ["this/msg/Foo", "os/msg/path", "bha_advisor_msgs/Advisory", "Advisory",
                                  "bha_advisor_msgs/msg/../x", "std_msgs/msg/String/extra", ""])
def test_message_class_refuses_unknown_or_malformed_names(name: str) -> None:
    before = set(sys.modules)
    with pytest.raises(BagError):
        message_class(name)
    assert not {m for m in set(sys.modules) - before if m.split(".")[0] in ("this", "os", "x")}


@settings(max_examples=200, deadline=None)
@given(name=st.text(max_size=40) | st.from_regex(r"[a-z_]{1,12}/msg/[A-Za-z]{1,12}", fullmatch=True))
def test_generated_type_names_import_nothing_unknown(name: str) -> None:
    before = set(sys.modules)
    try:
        cls = message_class(name)
    except BagError:
        pass
    else:
        assert cls.__module__.split(".")[0] == name.split("/")[0]
    new_roots = {m.split(".")[0] for m in set(sys.modules) - before}
    assert new_roots <= {name.split("/")[0]} and (not new_roots or name.split("/")[0].endswith(("_msgs",
                                                                                           "_interfaces")))


def test_play_of_a_bag_naming_this_msg_foo_imports_nothing(tmp_path: Path) -> None:
    bag = tmp_path / "zen.mcap"
    with open(bag, "wb") as fh:
        w = McapWriter(fh)
        w.start(profile="ros2", library="crafted")
        cid = w.register_channel("/zen", "cdr", w.register_schema("this/msg/Foo", "ros2msg", b"float64 x\n"))
        w.add_message(cid, log_time=1, data=b"\x00\x01\x00\x00" + bytes(8), publish_time=1)
        w.finish()
    env = dict(os.environ, ROS_DOMAIN_ID="117")
    res = subprocess.run([str(CLI), "play", str(bag), "--wait-subscribers", "0"], capture_output=True,
                         text=True, timeout=60, env=env, check=False)
    assert "Beautiful is better than ugly" not in res.stdout + res.stderr
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "this/msg/Foo" in res.stderr


def test_chunk_claiming_a_huge_size_is_damage_not_memory(tmp_path: Path) -> None:
    data, good, _ = _original("synthetic.mcap")
    # find the first chunk and rewrite its uncompressed_size field (after the two u64 times)
    import io
    import struct

    c = _Counting(io.BytesIO(data))
    start = c.count
    for r in StreamReader(c, emit_chunks=True).records:  # type: ignore[arg-type]
        if isinstance(r, Chunk):
            break
        start = c.count
    pos = start + 1 + 8 + 16  # opcode, record length, message start/end times
    assert struct.unpack_from("<Q", data, pos)[0] == r.uncompressed_size
    bad = data[:pos] + struct.pack("<Q", 1 << 62) + data[pos + 8:]
    (tmp_path / "b.mcap").write_bytes(bad)
    rep = BagReadReport(str(tmp_path / "b.mcap"))
    msgs = list(read_messages(tmp_path / "b.mcap", rep))
    assert rep.damage is not None and rep.damage.offset == start and "uncompressed" in rep.damage.reason
    # The first chunk held the schemas and channels: the summary section's copies let the
    # later chunks be read all the same.
    lost = [m for m in good if m.offset == start]
    assert 0 < len(lost) and [m.data for m in msgs] == [m.data for m in good if m.offset != start]
