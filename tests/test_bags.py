"""MCAP I/O: round trips through our reader and through rosbags, schemas, bytes, damage."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from bha_advisor.bag.bags import BagError, BagWriter, decode, read_all, recover, schema_text
from bha_advisor.msgs.messages import ADVISORY_TYPE, advisory_fields, sample_to_dict
from bha_advisor.params.table import build_from_params
from bha_advisor.ros.convert import advisory_to_msg, steering_to_msg, survey_to_msg, wob_to_msg
from bha_advisor.twin.advisor import Advisor, SteeringSample, SurveySample, WobSample

REPO = Path(__file__).resolve().parents[1]
MSGS = REPO / "msg_defs" / "bha_advisor_msgs" / "msg"
BAGS = REPO / "bags"
RERUN = Path(sys.executable).with_name("rerun")
SAMPLES = [
    WobSample(1_000_000_000, 150e3, 1234.5),
    SteeringSample(1_100_000_000, -3e3, math.nan),
    SurveySample(1_200_000_000, 1235.0, 0.4, 5.9),
    WobSample(2_000_000_000, 151e3),
]
TOPIC = {
    "bha_advisor_msgs/msg/WeightOnBit": "/wob",
    "bha_advisor_msgs/msg/SteeringCommand": "/rss_command",
    "bha_advisor_msgs/msg/SurveyStation": "/survey",
}


def write_samples(path: Path) -> None:
    with BagWriter(path) as w:
        for s in SAMPLES:
            t, d = sample_to_dict(s)
            w.write(TOPIC[t], t, d, s.stamp_ns)


def test_round_trip_through_our_reader(tmp_path: Path) -> None:
    bag = tmp_path / "a.mcap"
    write_samples(bag)
    msgs, rep = read_all(bag)
    assert rep.complete and rep.damage is None and rep.messages == 4
    assert [m.topic for m in msgs] == ["/wob", "/rss_command", "/survey", "/wob"]
    first = msgs[0].decode()
    assert first.wob_n == 150e3 and first.bit_depth_m == 1234.5 and first.header.stamp.sec == 1
    assert math.isnan(msgs[1].decode().toolface_rad) and msgs[2].decode().azimuth_rad == 5.9


def test_round_trip_through_rosbags(tmp_path: Path) -> None:
    bag = tmp_path / "b.mcap"
    write_samples(bag)
    with AnyReader([bag]) as reader:
        got = [(c.topic, c.msgtype, reader.deserialize(raw, c.msgtype), t) for c, t, raw in reader.messages()]
    assert [g[0] for g in got] == ["/wob", "/rss_command", "/survey", "/wob"]
    assert got[0][1] == "bha_advisor_msgs/msg/WeightOnBit" and got[0][2].wob_n == 150e3
    assert got[2][2].md_m == 1235.0 and got[2][2].header.stamp.nanosec == 200_000_000
    assert got[3][3] == 2_000_000_000


def test_advisories_readable_by_rosbags(tmp_path: Path) -> None:
    model, settings = build_from_params({})
    a = Advisor(model, settings)
    advs = [a.on_wob(SAMPLES[0]), a.on_steering(SAMPLES[1]), a.on_survey(SAMPLES[2])]
    bag = tmp_path / "adv.mcap"
    with BagWriter(bag) as w:
        for adv in advs:
            w.write("/advisory", ADVISORY_TYPE, advisory_fields(adv), adv.stamp_ns)
    with AnyReader([bag]) as reader:
        out = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()]
    assert out[0].status == 2 and "survey never received: no prediction" in out[0].reasons
    p = advs[2].prediction
    assert p is not None and out[2].build_rate_deg_per_30m == p.build_rate_deg_per_30m
    assert out[2].survey_stamp.nanosec == 200_000_000 and out[2].validity_mask == int(advs[2].flags)


def assert_same_cdr(ours: bytes, theirs: bytes, type_name: str) -> None:
    """Byte-identical but for CDR alignment padding, which Fast-CDR leaves uninitialized.

    Same length; every differing byte is padding (zero in ours); and the two decode to the
    same field values.
    """
    assert len(ours) == len(theirs)
    diff = [k for k, (a, b) in enumerate(zip(ours, theirs, strict=True)) if a != b]
    assert all(ours[k] == 0 for k in diff), diff
    assert repr(decode(type_name, ours)) == repr(decode(type_name, theirs))


def test_bytes_equal_rclpy_serialization(tmp_path: Path) -> None:
    bag = tmp_path / "c.mcap"
    write_samples(bag)
    msgs, _ = read_all(bag)
    expected = [
        serialize_message(wob_to_msg(SAMPLES[0])),
        serialize_message(steering_to_msg(SAMPLES[1])),
        serialize_message(survey_to_msg(SAMPLES[2])),
        serialize_message(wob_to_msg(SAMPLES[3])),
    ]
    for m, e in zip(msgs, expected, strict=True):
        assert_same_cdr(m.data, e, m.type_name)
    model, settings = build_from_params({})
    a = Advisor(model, settings)
    a.on_wob(SAMPLES[0])
    adv = a.on_survey(SAMPLES[2])
    with BagWriter(tmp_path / "d.mcap") as w:
        w.write("/advisory", ADVISORY_TYPE, advisory_fields(adv), adv.stamp_ns)
    (m,), _ = read_all(tmp_path / "d.mcap")
    assert_same_cdr(m.data, serialize_message(advisory_to_msg(adv)), ADVISORY_TYPE)


@pytest.mark.parametrize("name", ["WeightOnBit", "SteeringCommand", "SurveyStation", "Advisory"])
def test_schema_is_the_msg_text_with_dependencies(name: str) -> None:
    text = schema_text(f"bha_advisor_msgs/msg/{name}")
    own, *deps = text.split("=" * 80 + "\n")
    assert own.rstrip("\n") == (MSGS / f"{name}.msg").read_text().rstrip("\n")
    names = [d.split("\n", 1)[0] for d in deps]
    assert names == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    header = deps[0].split("\n", 1)[1]
    installed = Path(sys.prefix) / "share" / "std_msgs" / "msg" / "Header.msg"
    assert header.rstrip("\n") == installed.read_text().rstrip("\n")


def test_bundled_bags_open_in_rosbags() -> None:
    for bag in ("synthetic.mcap", "volve_f9a_12in.mcap", "volve_f9a_8in.mcap"):
        with AnyReader([BAGS / bag]) as reader:
            n = sum(1 for _ in reader.messages())
            topics = sorted(c.topic for c in reader.connections)
        ours, rep = read_all(BAGS / bag)
        assert rep.complete and n == len(ours) > 1000
        assert topics == ["/rss_command", "/survey", "/wob"]


def test_rerun_mcap_check_accepts_our_bags(tmp_path: Path) -> None:
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path))
    res = subprocess.run(
        [str(RERUN), "mcap", "check", str(BAGS / "synthetic.mcap")],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert "/survey" in res.stdout and "ok" in res.stdout


def test_damaged_bag_keeps_the_readable_part_and_names_the_offset() -> None:
    msgs, rep = read_all(BAGS / "damaged.mcap")
    assert not rep.complete and rep.damage is not None
    assert rep.damage.offset > 0 and "corrupt chunk" in rep.damage.reason and "CRC" in rep.damage.reason
    assert "damaged.mcap" in str(rep.damage) and str(rep.damage.offset) in str(rep.damage)
    good, _ = read_all(BAGS / "synthetic.mcap")
    assert 0.5 * len(good) < len(msgs) < len(good)
    # Nothing readable lost: the 5,063 messages before the bad chunk (bags/README.md), then,
    # the framing being intact, the chunks after it up to the truncation at 90 %.
    before = sum(1 for m in msgs if m.offset < rep.damage.offset)
    assert before == 5063
    assert [m.data for m in msgs[:before]] == [m.data for m in good[:before]]
    after = [m.data for m in msgs[before:]]
    start = next(k for k in range(before, len(good)) if good[k].data == after[0])
    assert 0 < start - before < 400  # only the bad chunk (16 KiB, about 245 messages) is missing
    assert after == [m.data for m in good[start:start + len(after)]]
    assert rep.damaged_regions == 2 and rep.skipped == 0  # the bad chunk and the truncation
    # the truncation at 90 %: the record it cuts ends the read (mid-header or mid-body)
    size = (BAGS / "damaged.mcap").stat().st_size
    assert 0.85 * size < rep.damages[1].offset < size
    assert any(cause in rep.damages[1].reason for cause in ("EndOfFile", "struct.error")), rep.damages[1]


def test_truncated_bag_and_recover(tmp_path: Path) -> None:
    src = BAGS / "synthetic.mcap"
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(src.read_bytes()[: int(src.stat().st_size * 0.6)])
    msgs, rep = read_all(cut)
    assert rep.damage is not None and "EndOfFile" in rep.damage.reason and len(msgs) > 0
    fixed = tmp_path / "fixed.mcap"
    rec = recover(cut, fixed)
    assert rec.messages == len(msgs)
    again, rep2 = read_all(fixed)
    assert rep2.complete and [m.data for m in again] == [m.data for m in msgs]
    with AnyReader([fixed]) as reader:
        assert sum(1 for _ in reader.messages()) == len(msgs)


def test_not_an_mcap_file(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not a bag at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        read_all(junk)
    with pytest.raises(BagError, match="cannot be opened"):
        read_all(tmp_path / "missing.mcap")
