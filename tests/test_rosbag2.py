"""rosbag2 conformance: QoS in every channel, metadata.yaml folders, RIHS01 type hashes.

The independent reader is rosbags' rosbag2 ``Reader``: it opens every folder ``replay`` and
``record`` write and every bundled bag, reads every message and the offered QoS profiles.
"""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosutil import Harness, start_node, stop_node

from bha_advisor.bag.bags import (
    QOS_KEY,
    TYPE_HASH_KEY,
    BagError,
    BagWriter,
    read_all,
    recorded_profiles,
    recover,
    schema_text,
)
from bha_advisor.bag.rosbag2 import METADATA_NAME, bag_metadata
from bha_advisor.cli import main
from bha_advisor.jobs.replay import replay
from bha_advisor.msgs import qos as table
from bha_advisor.msgs.messages import ADVISORY_TYPE, STEERING_TYPE, SURVEY_TYPE, WOB_TYPE
from bha_advisor.msgs.qos import QosError, QosSpec, dump_profiles, offered_qos, parse_profiles
from bha_advisor.msgs.typehash import TypeHashError, rihs01
from bha_advisor.params.safeyaml import read_yaml
from bha_advisor.params.table import defaults, params_from_yaml

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
CLI = Path(sys.executable).with_name("bha-advisor")
SHARE = Path(sys.prefix) / "share"
BUNDLED = ("synthetic.mcap", "volve_f9a_12in.mcap", "volve_f9a_8in.mcap")
INPUT_TOPICS = {"/wob": WOB_TYPE, "/rss_command": STEERING_TYPE, "/survey": SURVEY_TYPE}


def rosidl_hashes() -> dict[str, str]:
    """{type: RIHS01} from the type description files rosidl wrote into this environment."""
    out = {}
    for path in sorted(SHARE.glob("*/msg/*.json")):
        doc = json.loads(path.read_text(encoding="utf-8"))
        name = doc["type_description_msg"]["type_description"]["type_name"]
        out[name] = next(h["hash_string"] for h in doc["type_hashes"] if h["type_name"] == name)
    return out


def rosbags_qos(profiles: tuple[QosSpec, ...] | list[QosSpec]) -> list[Any]:
    """The profiles as rosbags parses them from our text (the value its Reader exposes)."""
    return parse_qos(dump_profiles(list(profiles)))


def read_folder(folder: Path) -> tuple[dict[str, Any], int]:
    """Connections by topic and the number of messages rosbags' Reader reads from a bag."""
    with Reader(folder) as reader:
        conns = {c.topic: c for c in reader.connections}
        count = sum(1 for _ in reader.messages())
        assert count == reader.message_count
    return conns, count


# -- RIHS01 ----------------------------------------------------------------------------------

def test_every_type_hash_rosidl_wrote_equals_ours() -> None:
    hashes = rosidl_hashes()
    for name in (ADVISORY_TYPE, WOB_TYPE, STEERING_TYPE, SURVEY_TYPE, "std_msgs/msg/Char",
                 "diagnostic_msgs/msg/DiagnosticArray", "sensor_msgs/msg/PointCloud2"):
        assert name in hashes  # the bha_advisor_msgs build and the Jazzy wheels ship them
    assert len(hashes) > 100
    wrong = {n: h for n, h in hashes.items() if rihs01(n, schema_text(n)) != h}
    assert wrong == {}


def test_rosbags_hash_equals_ours_for_the_bundled_types() -> None:
    store = get_typestore(Stores.EMPTY)
    for name in (ADVISORY_TYPE, WOB_TYPE, STEERING_TYPE, SURVEY_TYPE):
        store.register(get_types_from_msg(schema_text(name), name))
        assert store.hash_rihs01(name) == rihs01(name, schema_text(name))


_PRIMS = ("bool", "byte", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
          "float32", "float64", "string")
_SUFFIX = st.sampled_from(["", "[]", "[3]", "[<=4]"])
_NAMES = st.lists(st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True), min_size=0, max_size=6, unique=True)


@st.composite
def _definitions(draw: st.DrawFn) -> tuple[str, str]:
    """A nested message (``gen_msgs/msg/Inner``, maybe empty) and one using it."""
    def fields(allow_nested: bool) -> list[str]:
        out = []
        for name in draw(_NAMES):
            base = draw(st.sampled_from((*_PRIMS, "string<=7", "Inner") if allow_nested
                                        else (*_PRIMS, "string<=7")))
            out.append(f"{base}{draw(_SUFFIX)} {name}")
        return out

    inner = "\n".join(fields(False))
    outer = "\n".join([*fields(True), "Inner last"])
    return inner, outer


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_definitions())
def test_rosbags_hash_equals_ours_for_generated_messages(defs: tuple[str, str]) -> None:
    inner, outer = defs
    schema = f"{outer}\n{'=' * 80}\nMSG: gen_msgs/Inner\n{inner}\n"
    store = get_typestore(Stores.EMPTY)
    store.register({**get_types_from_msg(inner, "gen_msgs/msg/Inner"),
                    **get_types_from_msg(outer, "gen_msgs/msg/Outer")})
    assert rihs01("gen_msgs/msg/Outer", schema) == store.hash_rihs01("gen_msgs/msg/Outer")
    assert rihs01("gen_msgs/msg/Inner", inner) == store.hash_rihs01("gen_msgs/msg/Inner")


def test_a_schema_missing_a_referenced_type_has_no_hash() -> None:
    with pytest.raises(TypeHashError, match="no definition of gen_msgs/msg/Inner"):
        rihs01("gen_msgs/msg/Outer", "Inner a\n")


# -- the QoS table and its YAML --------------------------------------------------------------

_DUR = st.one_of(st.just(table.INFINITE_NS), st.integers(0, table.INFINITE_NS))
_SPECS = st.builds(QosSpec, reliability=st.sampled_from(table.RELIABILITY),
                   durability=st.sampled_from(table.DURABILITY), history=st.sampled_from(table.HISTORY),
                   depth=st.integers(0, 2**31), deadline_ns=_DUR, lifespan_ns=_DUR,
                   liveliness=st.sampled_from(table.LIVELINESS), liveliness_lease_duration_ns=_DUR,
                   avoid_ros_namespace_conventions=st.booleans())


@given(st.lists(_SPECS, max_size=4))
def test_profiles_round_trip_through_our_text_and_rosbags(profiles: list[QosSpec]) -> None:
    text = dump_profiles(profiles)
    assert parse_profiles(text) == tuple(profiles)
    theirs = parse_qos(text)
    assert [(q.history.name.lower(), q.depth, q.reliability.name.lower(), q.durability.name.lower(),
             q.deadline.sec * table.NS_PER_S + q.deadline.nsec, q.liveliness.name.lower(),
             q.avoid_ros_namespace_conventions) for q in theirs] == [
        (p.history, p.depth, p.reliability, p.durability, p.deadline_ns, p.liveliness,
         p.avoid_ros_namespace_conventions) for p in profiles]


@given(st.text(max_size=300))
def test_any_text_parses_or_is_one_qos_error(text: str) -> None:
    try:
        parse_profiles(text)
    except QosError as exc:
        assert "\n" not in str(exc).strip()


@pytest.mark.parametrize(("text", "what"), [
    ("- history: keep_last\n", "missing depth"),
    ("history: keep_last", "must be a list"),
    (dump_profiles([table.LATCHED]).replace("reliable", "sometimes"), "reliability 'sometimes'"),
    (dump_profiles([table.LATCHED]).replace("depth: 1", "depth: -1"), "depth '-1'"),
    (dump_profiles([table.LATCHED]).replace("nsec: 854775807", "nsec: x", 1), "deadline.nsec 'x'"),
])
def test_bad_profiles_are_named(text: str, what: str) -> None:
    with pytest.raises(QosError, match=re.escape(what)):
        parse_profiles(text)


def test_the_table_is_the_nodes() -> None:
    """The depths are the node's parameter defaults; latched topics are transient local."""
    d = defaults()
    assert offered_qos(ADVISORY_TYPE).depth == d["qos.advisory_depth"] == table.ADVISORY_DEPTH
    assert offered_qos(WOB_TYPE).depth == d["qos.input_depth"] == table.INPUT_DEPTH
    for name in (ADVISORY_TYPE, SURVEY_TYPE, "bha_advisor_msgs/msg/CalibrationState"):
        spec = offered_qos(name)
        assert (spec.durability, spec.reliability) == ("transient_local", "reliable")
    for name in (WOB_TYPE, STEERING_TYPE, "diagnostic_msgs/msg/DiagnosticArray"):
        spec = offered_qos(name)
        assert (spec.durability, spec.reliability) == ("volatile", "reliable")


# -- bags ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_bags_open_in_rosbags_with_the_tables_qos(name: str) -> None:
    hashes = rosidl_hashes()
    ours, rep = read_all(BAGS / name)
    assert rep.complete
    conns, count = read_folder(BAGS / name)
    assert count == len(ours) > 1000
    assert {t: c.msgtype for t, c in conns.items()} == INPUT_TOPICS
    for topic, c in conns.items():
        assert c.ext.offered_qos_profiles == rosbags_qos([offered_qos(c.msgtype)]), topic
    assert conns["/survey"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
    for m in ours:
        assert m.channel_metadata is not None
        assert m.channel_metadata[TYPE_HASH_KEY] == hashes[m.type_name]


def test_the_damaged_bag_carries_the_qos_in_its_readable_part() -> None:
    msgs, rep = read_all(BAGS / "damaged.mcap")
    assert rep.damage is not None and len(msgs) > 5000
    assert {m.topic: recorded_profiles(m.channel_metadata) for m in msgs} == {
        t: (offered_qos(ty),) for t, ty in INPUT_TOPICS.items()}


def test_a_replay_folder_is_a_rosbag2_bag(tmp_path: Path) -> None:
    out = tmp_path / "replay"
    replay(BAGS / "volve_f9a_8in.mcap", out, params_from_yaml(BAGS / "volve_f9a_8in_params.yaml"),
           progress=False)
    ours, rep = read_all(out / "advisories.mcap")
    conns, count = read_folder(out)
    assert rep.complete and count == len(ours) > 100
    adv = conns["/advisory"]
    assert adv.msgtype == ADVISORY_TYPE and adv.digest == rosidl_hashes()[ADVISORY_TYPE]
    assert adv.ext.offered_qos_profiles == rosbags_qos([offered_qos(ADVISORY_TYPE)])
    assert adv.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
    info = read_yaml(out / METADATA_NAME)["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == ["advisories.mcap"] and info["message_count"] == count
    start, end = min(m.log_time_ns for m in ours), max(m.log_time_ns for m in ours)
    assert info["starting_time"]["nanoseconds_since_epoch"] == start
    assert info["duration"]["nanoseconds"] == end - start
    (topic,) = info["topics_with_message_count"]
    assert topic["message_count"] == count and topic["topic_metadata"]["serialization_format"] == "cdr"
    assert topic["topic_metadata"]["offered_qos_profiles"] == [offered_qos(ADVISORY_TYPE).as_dict()]


def test_two_replays_write_the_same_metadata(tmp_path: Path) -> None:
    for name in ("a", "b"):
        replay(BAGS / "synthetic.mcap", tmp_path / name, {}, progress=False)
    first, second = ((tmp_path / e / METADATA_NAME).read_bytes() for e in ("a", "b"))
    assert first == second


def test_simulate_writes_the_tables_qos(tmp_path: Path) -> None:
    out = tmp_path / "sim.mcap"
    assert main(["simulate", "--out", str(out)]) == 0
    conns, count = read_folder(out)
    assert count > 1000
    assert {t: c.ext.offered_qos_profiles for t, c in conns.items()} == {
        t: rosbags_qos([offered_qos(ty)]) for t, ty in INPUT_TOPICS.items()}


def test_recover_keeps_the_recorded_qos(tmp_path: Path) -> None:
    """A copied channel keeps its source's offered profiles (here: as a graph reports them)."""
    graph = QosSpec("best_effort", "volatile", history="unknown", depth=0)
    src = tmp_path / "src.mcap"
    with BagWriter(src, qos={"/wob": [graph, table.sensor_input(5)]}) as w:
        for k in range(50):
            w.write("/wob", WOB_TYPE, {"header": {"stamp": {"sec": k, "nanosec": 0}, "frame_id": ""},
                                       "wob_n": 1e5 + k, "bit_depth_m": 1000.0}, k * 1_000_000_000)
            w.write("/survey", SURVEY_TYPE, {"header": {"stamp": {"sec": k, "nanosec": 0}, "frame_id": ""},
                                             "md_m": 1000.0 + k, "inclination_rad": 0.5,
                                             "azimuth_rad": 1.0}, k * 1_000_000_000)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(src.read_bytes()[: int(src.stat().st_size * 0.8)])
    fixed = tmp_path / "fixed.mcap"
    rep = recover(cut, fixed)
    assert rep.messages > 0
    conns, count = read_folder(fixed)
    assert count == rep.messages
    assert conns["/wob"].ext.offered_qos_profiles == rosbags_qos([graph, table.sensor_input(5)])
    assert conns["/survey"].ext.offered_qos_profiles == rosbags_qos([offered_qos(SURVEY_TYPE)])


def test_metadata_of_a_file_without_summary_is_one_bag_error(tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes((BAGS / "synthetic.mcap").read_bytes()[:50_000])
    with pytest.raises(BagError, match=r"cut\.mcap: no readable MCAP summary") as exc:
        bag_metadata(tmp_path, ["cut.mcap"])
    assert "\n" not in str(exc.value)


def test_metadata_of_a_missing_file_or_a_folder_is_one_bag_error(tmp_path: Path) -> None:
    (tmp_path / "dir.mcap").mkdir()
    for name, what in (("gone.mcap", "no such file"), ("dir.mcap", "is a directory")):
        with pytest.raises(BagError, match=what) as exc:
            bag_metadata(tmp_path, [name])
        assert name in str(exc.value) and "\n" not in str(exc.value)


def test_channel_metadata_is_rosbag2s_keys() -> None:
    msgs, _ = read_all(BAGS / "synthetic.mcap")
    assert set(msgs[0].channel_metadata or {}) == {QOS_KEY, TYPE_HASH_KEY}


# -- play and record on the live graph --------------------------------------------------------

def test_play_offers_the_recorded_qos_or_the_tables() -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from bha_advisor.ros.live import qos_for

    latched = qos_for(SURVEY_TYPE)  # no recorded offer: the table
    assert (latched.reliability, latched.durability, latched.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, table.SURVEY_DEPTH)
    best_effort = QosSpec("best_effort", "volatile", history="unknown", depth=0)
    got = qos_for(WOB_TYPE, {QOS_KEY: dump_profiles([best_effort, best_effort])})
    assert (got.reliability, got.durability, got.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, table.INPUT_DEPTH)
    mixed = qos_for(SURVEY_TYPE, {QOS_KEY: dump_profiles([best_effort, table.SURVEY])})
    assert mixed.durability == DurabilityPolicy.TRANSIENT_LOCAL  # offers disagree: the table's
    garbage = qos_for(SURVEY_TYPE, {QOS_KEY: "- [unreadable"})
    assert garbage.durability == DurabilityPolicy.TRANSIENT_LOCAL



@pytest.mark.slow
def test_a_recording_is_a_rosbag2_bag_with_the_offered_qos(tmp_path: Path) -> None:
    """Record the node's advisories and a harness's inputs; rosbags reads the folder back.

    The recorded profiles are the publishers' offers as the graph reports them: equal to the
    table (history and depth of a publisher in the same process are reported as ``unknown``, 0;
    of one in another process, as here, as offered).
    """
    out = tmp_path / "run"
    node = start_node("-r", "wob:=/wob", "-r", "survey:=/survey", "-r", "rss_command:=/rss_command")
    h = Harness("rosbag2_harness")
    rec = None
    try:
        assert h.wait_for(lambda: h.wob.get_subscription_count() > 0, 30.0), "node did not subscribe"
        rec = subprocess.Popen([str(CLI), "record", "--topics", "wob", "survey", "advisory",
                                "--out", str(out), "--flush-period", "0.2"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert h.wait_for(lambda: min(h.wob.get_subscription_count(), h.survey.get_subscription_count()) > 1,
                          60.0), "recorder did not subscribe"
        # The recorder's advisory reader too (the harness's is the other one): an advisory sent
        # before the node has seen it reaches the recorder only through the latched sample.
        assert h.wait_for(lambda: h.node.count_subscribers("/advisory") > 1, 60.0), \
            "recorder did not subscribe to /advisory"
        h.send_survey(1.0, 1000.0, 0.5)
        for k in range(40):
            h.send_steer(1.0 + k, 0.0)
            h.send_wob(1.0 + k, 1.5e5)
            h.spin_for(0.05)
        assert h.wait_for(lambda: len(h.advisories) > 0, 30.0), "no advisory"
        h.spin_for(1.0)
        rec.send_signal(signal.SIGINT)
        _, stderr = rec.communicate(timeout=60)
        assert rec.returncode == 0, stderr
    finally:
        h.close()
        if rec is not None and rec.poll() is None:
            rec.kill()
        stop_node(node, signal.SIGINT)
    assert sorted(p.name for p in out.iterdir()) == [METADATA_NAME, "run_0.mcap"]
    ours, rep = read_all(out / "run_0.mcap")
    conns, count = read_folder(out)
    assert rep.complete and count == len(ours) > 0
    assert set(conns) == {"/wob", "/survey", "/advisory"}
    for topic, c in conns.items():
        (offer,) = c.ext.offered_qos_profiles  # one publisher each
        unknown_history = dataclasses.replace(offered_qos(c.msgtype), history="unknown", depth=0)
        assert offer in rosbags_qos([offered_qos(c.msgtype), unknown_history]), (topic, offer)
        assert c.digest == rosidl_hashes()[c.msgtype]
    assert conns["/advisory"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
    assert conns["/wob"].ext.offered_qos_profiles[0].durability.name == "VOLATILE"
