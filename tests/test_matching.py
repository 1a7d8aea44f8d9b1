"""bha_advisor/ros/matching.py on real DDS: the graph wait and the first-sample acknowledgement.

The subscriber is a separate process (its own participant, matched over the loopback
profile's UDP), as the advisor node, ``record`` and the tests' harness are to each other.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.publisher import Publisher
from std_msgs.msg import Int64

from bha_advisor.ros.matching import DeliveryGate, unmatched_message, wait_for_subscribers
from bha_advisor.ros.profiles import input_qos

TOPIC = "/matching_probe"
N_SAMPLES = 200
PUBLISH_PERIOD_S = 0.005
# A subscriber that prints each value it receives, one a line, until it has N_SAMPLES or
# is signalled; volatile and reliable as the advisor node's inputs.
SUBSCRIBER = f"""
import signal, sys
from bha_advisor.ros.dds import use_loopback_by_default
use_loopback_by_default()
import rclpy
from rclpy.node import Node
from std_msgs.msg import Int64
from bha_advisor.ros.profiles import input_qos
rclpy.init()
node = Node("matching_probe_subscriber")
got = []
node.create_subscription(Int64, "{TOPIC}", lambda m: got.append(m.data), input_qos(1000))
signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
print("up", flush=True)
try:
    while len(got) < {N_SAMPLES}:
        rclpy.spin_once(node, timeout_sec=0.05)
finally:
    print(" ".join(map(str, got)), flush=True)
"""


@pytest.fixture
def publisher() -> Iterator[Publisher]:
    context = Context()
    rclpy.init(context=context)
    node = Node("matching_probe_publisher", context=context)
    yield node.create_publisher(Int64, TOPIC, input_qos(1000))
    node.destroy_node()
    rclpy.shutdown(context=context)


def _subscriber() -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "up", proc.stderr
    return proc


def test_without_a_subscriber_the_wait_names_the_topic_after_the_timeout(publisher: Publisher) -> None:
    t0 = time.monotonic()
    missing = wait_for_subscribers({TOPIC: publisher}, 0.3)
    assert missing == [TOPIC] and time.monotonic() - t0 >= 0.3
    assert unmatched_message(missing, 0.3) == f"no subscriber matched {TOPIC} within 0.3 s"
    stop = threading.Event()
    stop.set()  # a stop request ends the wait at once
    assert wait_for_subscribers({TOPIC: publisher}, 60.0, stop=stop) == [TOPIC]


def test_a_sample_nobody_subscribes_to_does_not_open_the_gate(publisher: Publisher) -> None:
    gate = DeliveryGate(5.0)
    assert gate.publish(publisher, Int64(data=1))  # nothing to acknowledge: no wait
    assert gate.unconfirmed == [] and gate.waited_s < 5.0
    assert not gate.is_open(publisher)  # the next sample is still gated


@pytest.mark.slow
def test_a_subscriber_matched_before_the_first_sample_receives_every_sample_in_order(
        publisher: Publisher) -> None:
    sub = _subscriber()
    try:
        missing = wait_for_subscribers({TOPIC: publisher}, 60.0)
        assert not missing, unmatched_message(missing, 60.0)
        gate = DeliveryGate(60.0)
        for k in range(N_SAMPLES):
            assert gate.publish(publisher, Int64(data=k))
            time.sleep(PUBLISH_PERIOD_S)
        assert gate.unconfirmed == [] and gate.is_open(publisher) and gate.waited_s > 0.0
        out, err = sub.communicate(timeout=60)
    finally:
        if sub.poll() is None:
            sub.kill()
            sub.communicate(timeout=10)
    got = [int(v) for v in out.split()]
    lost_at_start = got[0] if got else N_SAMPLES
    assert lost_at_start == 0, f"the first {lost_at_start} samples were lost"
    assert got == list(range(N_SAMPLES)), err


@pytest.mark.slow
def test_a_subscriber_that_never_acknowledges_costs_one_timeout_and_is_named(publisher: Publisher) -> None:
    sub = _subscriber()
    try:
        missing = wait_for_subscribers({TOPIC: publisher}, 60.0)
        assert not missing, unmatched_message(missing, 60.0)
        assert DeliveryGate(60.0).publish(publisher, Int64(data=0))  # the subscriber answers
        sub.send_signal(signal.SIGSTOP)  # still matched, but its DDS threads no longer answer
        gate = DeliveryGate(1.0)
        assert not gate.publish(publisher, Int64(data=1))
        assert gate.unconfirmed == [TOPIC] and gate.is_open(publisher) and gate.waited_s >= 1.0
        waited = gate.waited_s
        assert gate.publish(publisher, Int64(data=2))  # not waited for again
        assert gate.waited_s == waited
    finally:
        sub.send_signal(signal.SIGCONT)
        sub.kill()
        sub.communicate(timeout=10)
