"""Live bag tools on real DDS: recorder SIGKILL recovery, and live replay = offline replay."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from bha_advisor_msgs.msg import Advisory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosutil import PARAMS_FILE, Harness, start_node, stop_node

from bha_advisor.bag.bags import BagWriter, read_all
from bha_advisor.jobs.replay import replay
from bha_advisor.msgs.messages import INPUT_TOPICS, InputSample, sample_to_dict
from bha_advisor.params.table import params_from_yaml
from bha_advisor.ros.live import bag_file_name
from bha_advisor.ros.matching import unmatched_message, wait_for_subscribers
from bha_advisor.twin.advisor import SteeringSample, SurveySample, WobSample
from bha_advisor.twin.samples_continuous import ContinuousInclinationSample
from bha_advisor.units import NS_PER_S

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
BAG = REPO / "bags" / "synthetic.mcap"
PUBLISH_HZ = 200.0
CATCH_UP_S = 180.0  # s the node gets to advise on the last inputs played
RECORD_WOB_N = 400  # WOB samples of the play -> record bag (4 s at 100 Hz)
FLUSH_PERIOD_S = 0.2
PLAY_RATE = 1000.0  # 10 h of synthetic drilling in 36 s: about 200 messages/s (at 3000x a CPU-starved node
# on a loaded 2-core machine sees a WOB and the steering command of one step swapped, see test_wits_e2e)


@pytest.mark.slow
def test_recorder_killed_with_sigkill_loses_at_most_the_last_chunk(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    h = Harness("rec_harness")
    rec = subprocess.Popen(
        [str(CLI), "record", "--topics", "wob", "--out", str(out), "--flush-period", str(FLUSH_PERIOD_S)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        missing = wait_for_subscribers({"/wob": h.wob}, 20.0, spin=h.spin_for)
        assert not missing, unmatched_message(missing, 20.0)
        sent = 0
        t0 = time.monotonic()
        while time.monotonic() - t0 < 3.0:
            h.send_wob(100.0 + sent * 0.005, 1e5 + sent)
            sent += 1
            h.spin_for(1.0 / PUBLISH_HZ)
        time.sleep(5 * FLUSH_PERIOD_S)  # let the recorder take in everything already sent
        rec.send_signal(signal.SIGKILL)
        rec.wait(10)
    finally:
        h.close()
        if rec.poll() is None:
            rec.kill()
    # The bag folder grows in a temporary folder beside --out, renamed onto it only when the
    # recording ends: after SIGKILL, --out does not exist and the temporary holds what was flushed.
    assert not out.exists()
    (partial,) = tmp_path.glob(".rec.*.tmp/.rec_0.mcap.*.tmp")
    assert str(partial) in rec.stdout.read() if rec.stdout else False  # the recorder named it
    msgs, rep = read_all(partial)
    assert not rep.complete and rep.damage is not None  # no footer: killed mid-write
    values = [m.decode().wob_n for m in msgs]
    # No start-up loss: the harness's first sample waited for the recorder's acknowledgement.
    assert values, "nothing recorded"
    lost_at_start = round(values[0] - 1e5)
    assert lost_at_start == 0, f"the first {lost_at_start} samples were lost"
    assert values == [1e5 + k for k in range(len(values))]  # contiguous, in order
    # Everything but the last chunk: at most one flush period of messages may be missing.
    assert len(values) >= sent - PUBLISH_HZ * FLUSH_PERIOD_S - 5, (len(values), sent)
    fixed = tmp_path / "fixed.mcap"
    res = subprocess.run(
        [str(CLI), "recover", str(partial), "--out", str(fixed)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert res.returncode == 0 and f"recovered {len(values)} messages" in res.stdout, res.stdout + res.stderr
    again, rep2 = read_all(fixed)
    assert rep2.complete and len(again) == len(values)


@pytest.mark.slow
def test_a_recorder_started_before_play_records_every_message(tmp_path: Path) -> None:
    """No start-up loss: play waits for the recorder's subscriptions and for the acknowledgement
    of each topic's first message, so the recording holds the bag's messages, byte for byte."""
    bag, out = tmp_path / "inputs.mcap", tmp_path / "recorded"
    t0_ns = 1_800_000_000 * NS_PER_S
    with BagWriter(bag) as w:
        for k in range(RECORD_WOB_N):  # 100 Hz of WOB, 10 Hz of steering and continuous
            # inclination, a survey a second
            samples: list[InputSample] = [
                WobSample(t0_ns + k * NS_PER_S // 100, 1e5 + k, 1000.0 + 0.01 * k)]
            if k % 10 == 5:
                samples.append(SteeringSample(t0_ns + k * NS_PER_S // 100 + 1, 2e3 + k))
                samples.append(ContinuousInclinationSample(t0_ns + k * NS_PER_S // 100 + 3,
                                                           990.0 + 0.01 * k, 0.3 + 1e-5 * k, 1.0))
            if k % 100 == 50:
                samples.append(SurveySample(t0_ns + k * NS_PER_S // 100 + 2, 1000.0 + 0.01 * k, 0.3, 1.0))
            for smp in samples:
                type_name, d = sample_to_dict(smp)
                w.write(INPUT_TOPICS[type_name], type_name, d, smp.stamp_ns)
    sent, _ = read_all(bag)
    rec = subprocess.Popen([str(CLI), "record", "--topics", "wob", "rss_command", "survey",
                            "continuous_inclination",
                            "--out", str(out)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        played = subprocess.run([str(CLI), "play", str(bag), "--wait-subscribers", "60"],
                                capture_output=True, text=True, timeout=180, check=False)
        assert played.returncode == 0 and "warning" not in played.stderr, played.stdout + played.stderr
        rec.send_signal(signal.SIGINT)  # play ended once the recorder acknowledged everything
        rec_out, rec_err = rec.communicate(timeout=60)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.communicate(timeout=10)
    assert rec.returncode == 0, rec_out + rec_err
    got, rep = read_all(out / bag_file_name(out))
    assert rep.complete
    for topic in INPUT_TOPICS.values():
        want = [m.data for m in sent if m.topic == topic]
        have = [m.data for m in got if m.topic == topic]
        lost_at_start = next((i for i, d in enumerate(want) if have and d == have[0]), len(want))
        assert lost_at_start == 0, f"{topic}: the first {lost_at_start} messages were lost"
        assert have == want, (topic, len(have), len(want))


def _key(a: object) -> tuple[int, int, int]:
    def ns(t: object) -> int:
        return int(t.sec) * 1_000_000_000 + int(t.nanosec)  # type: ignore[attr-defined]

    return ns(a.wob_stamp), ns(a.force_stamp), ns(a.survey_stamp)  # type: ignore[attr-defined]


@pytest.mark.slow
def test_live_replay_equals_offline_replay(tmp_path: Path) -> None:
    """Play the synthetic bag into the real node; compare with the offline replay.

    Topics are separate DDS streams, so the node may see a WOB and the steering command of
    the same step in either order; advisories are therefore matched by the stamps of the
    inputs they used. Tolerances: every matched advisory equal to the offline one (build
    rate, tilt and recommended force to rel 1e-12); at least 95 % of the offline advisories
    seen live; the last advisories equal.
    """
    offline_dir = tmp_path / "offline"
    replay(BAG, offline_dir, params_from_yaml(PARAMS_FILE), progress=False)
    offline_msgs, _ = read_all(offline_dir / "advisories.mcap")
    offline = {_key(d): d for d in (m.decode() for m in offline_msgs)}
    node = start_node(
        "-p",
        "qos.advisory_depth:=100000",
        "-r",
        "wob:=/wob",
        "-r",
        "survey:=/survey",
        "-r",
        "rss_command:=/rss_command",
    )
    h = Harness("live_harness")
    live: list[Advisory] = []
    deep = QoSProfile(
        depth=100000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    h.node.create_subscription(Advisory, "advisory", live.append, deep)
    try:
        assert h.wait_for(lambda: bool(live), 20.0)
        play = subprocess.Popen(
            [str(CLI), "play", str(BAG), "--rate", str(PLAY_RATE)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        while play.poll() is None:
            h.spin_for(0.1)
        assert play.returncode == 0, play.stderr.read() if play.stderr else ""
        last = _key(offline_msgs[-1].decode())  # the node may be behind on a loaded machine
        h.wait_for(lambda: bool(live) and _key(live[-1]) == last, CATCH_UP_S)
    finally:
        h.close()
        code, out = stop_node(node, signal.SIGINT)
    assert code == 0, out
    matched = [a for a in live if _key(a) in offline]
    assert len(matched) >= 0.95 * len(offline), (len(matched), len(offline), len(live))
    for a in matched:
        o = offline[_key(a)]
        for f in ("build_rate_deg_per_30m", "bit_tilt_rad", "recommended_force_n", "overgauge"):
            x, y = getattr(a, f), getattr(o, f)
            assert (math.isnan(x) and math.isnan(y)) or abs(x - y) <= 1e-12 * abs(y), (f, x, y)
        assert a.status == o.status and a.validity_mask == o.validity_mask, (list(a.reasons), list(o.reasons))
    assert _key(live[-1]) == _key(offline_msgs[-1].decode())
