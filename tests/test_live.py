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

from bha_advisor.io.bags import read_all
from bha_advisor.io.params import params_from_yaml
from bha_advisor.jobs.replay import replay

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
BAG = REPO / "bags" / "synthetic.mcap"
PUBLISH_HZ = 200.0
FLUSH_PERIOD_S = 0.2
STARTUP_LOSS_S = 1.0  # s: the most a DDS match may take to complete at the subscriber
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
        assert h.wait_for(lambda: h.wob.get_subscription_count() > 0, 20.0), "recorder did not subscribe"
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
    # DDS may drop the first samples while the recorder's side of the match completes (seen
    # with the loopback profile: 42 samples, 0.2 s): at most STARTUP_LOSS_S of them.
    first = round(values[0] - 1e5) if values else 0
    assert 0 <= first <= PUBLISH_HZ * STARTUP_LOSS_S, first
    assert values == [1e5 + first + k for k in range(len(values))]  # contiguous, in order
    # Everything but the last chunk: at most one flush period of messages may be missing.
    assert len(values) >= sent - first - PUBLISH_HZ * FLUSH_PERIOD_S - 5, (len(values), sent, first)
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
        h.spin_for(2.0)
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
