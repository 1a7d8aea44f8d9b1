"""Live bag tools on the ROS graph: ``play`` (like ``ros2 bag play``) and ``record``.

The ``ros2`` CLI and rosbag2 are not available from the PyPI wheels, so these are ours.
Both move raw CDR bytes: play publishes the bag's serialized messages as they are, record
subscribes in raw mode and writes what arrives, so no message is re-encoded.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
import signal
import sys
import threading
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TextIO

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import try_shutdown

from bha_advisor.bag.bags import BagError, BagReadReport, BagWriter, read_messages, recorded_profiles
from bha_advisor.bag.rosbag2 import METADATA_NAME, write_metadata
from bha_advisor.io.atomic import atomic_dir
from bha_advisor.msgs.qos import offered_qos
from bha_advisor.ros.dds import use_loopback_by_default
from bha_advisor.ros.matching import DeliveryGate, unmatched_message, wait_acknowledged, wait_for_subscribers
from bha_advisor.ros.profiles import profile, spec_of
from bha_advisor.units import NS_PER_S

DISCOVERY_POLL_S = 0.05  # s between graph polls while waiting for topics or subscribers
ACK_TIMEOUT_S = 10.0  # s a subscriber gets to acknowledge play's first sample of a topic, and the last
DRAIN_S = 5.0  # s at most that record spins after a stop request, writing what already arrived
MAX_SLEEP_S = 0.1  # s: the longest sleep between messages, so a stop request is seen quickly
MAX_FLUSH_PERIOD_S = 86_400.0  # s: a flush bounds what a kill loses; rclpy's timer overflows near 1e10 s


# The message packages play and record may import: bha_advisor's own and the ROS 2 common
# interfaces of the Jazzy wheels. A bag's schema name or a graph's topic type is untrusted
# input, so no other module is ever imported because of one.
KNOWN_MESSAGE_PACKAGES = frozenset({
    "bha_advisor_msgs", "builtin_interfaces", "std_msgs", "diagnostic_msgs", "geometry_msgs",
    "sensor_msgs", "nav_msgs", "rcl_interfaces", "rosgraph_msgs", "std_srvs", "trajectory_msgs",
    "visualization_msgs", "shape_msgs", "actionlib_msgs", "stereo_msgs",
})
_TYPE_NAME = re.compile(r"^(?P<pkg>[a-z][a-z0-9_]*)/msg/(?P<name>[A-Z][A-Za-z0-9]*)$")


def message_class(type_name: str) -> Any:
    """The generated Python class of ``pkg/msg/Name``, for a package of KNOWN_MESSAGE_PACKAGES.

    Raises:
        BagError: the name is not ``pkg/msg/Name``, the package is not a known message
            package, or it is not importable (not built into this environment).
    """
    m = _TYPE_NAME.match(type_name)
    if m is None:
        raise BagError(f"message type {type_name[:80]!r} is not pkg/msg/Name")
    pkg, name = m["pkg"], m["name"]
    if pkg not in KNOWN_MESSAGE_PACKAGES:
        raise BagError(f"message type {type_name}: package {pkg!r} is not a known message package "
                       f"(known: {', '.join(sorted(KNOWN_MESSAGE_PACKAGES))})")
    try:
        cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not available in this environment") from None
    if not hasattr(cls, "_TYPE_SUPPORT") and not hasattr(type(cls), "_TYPE_SUPPORT"):
        raise BagError(f"message type {type_name}: {pkg}.msg.{name} is not a generated message class")
    return cls


_PLAYABLE = {"reliability": ("reliable", "best_effort"), "durability": ("volatile", "transient_local")}


def qos_for(type_name: str, channel_metadata: Mapping[str, str] | None = None) -> QoSProfile:
    """The QoS ``play`` offers a topic with.

    The table's profile of the type (:func:`bha_advisor.msgs.qos.offered_qos`); when the bag's
    channel recorded offers that agree on reliability and durability, those two are taken from
    them, as ``ros2 bag play`` does (history and depth stay the table's: they do not affect
    matching).
    """
    spec = offered_qos(type_name)
    recorded = recorded_profiles(channel_metadata) or ()
    kinds = {(p.reliability, p.durability) for p in recorded}
    if len(kinds) == 1:
        ((reliability, durability),) = kinds
        if reliability in _PLAYABLE["reliability"] and durability in _PLAYABLE["durability"]:
            spec = dataclasses.replace(spec, reliability=reliability, durability=durability)
    return profile(spec)


PROGRESS_PERIOD_S = 0.5  # s between refreshes of the progress line


class LiveProgress:
    """One status line (messages, rate, elapsed; for play the bag position), refreshed in place.

    On by default only when ``stream`` is a terminal; ``enabled=False`` (``--quiet``) silences it.
    """

    def __init__(self, verb: str, *, bag_span_s: float | None = None, total: int | None = None,
                 stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.verb, self.bag_span_s, self.total = verb, bag_span_s, total
        self.t0 = time.monotonic()
        self._last = -math.inf
        self.lines = 0

    def line(self, n: int, position_s: float | None = None) -> str:
        elapsed = time.monotonic() - self.t0
        rate = n / elapsed if elapsed > 0 else 0.0
        text = f"{self.verb} {n}" + (f"/{self.total}" if self.total is not None else "") + " messages"
        text += f", {rate:.1f} msg/s, elapsed {elapsed:.1f} s"
        if position_s is not None and self.bag_span_s is not None:
            text += f", bag position {position_s:.1f}/{self.bag_span_s:.1f} s"
        return text

    def update(self, n: int, position_s: float | None = None, force: bool = False) -> None:
        now = time.monotonic()
        if not self.enabled or (not force and now - self._last < PROGRESS_PERIOD_S):
            return
        self._last = now
        self.stream.write("\r" + self.line(n, position_s) + "   ")
        self.stream.flush()
        self.lines += 1

    def close(self, n: int, position_s: float | None = None) -> None:
        if self.enabled:
            self.update(n, position_s, force=True)
            self.stream.write("\n")
            self.stream.flush()


def _stop_event() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def play(bag: str | Path, *, rate: float = 1.0, topics: set[str] | None = None,
         wait_subscribers_s: float = 5.0, progress: bool | None = None) -> int:
    """Publish a bag with its original timing scaled by ``rate``; returns messages sent.

    Messages go out in log-time order. Publishing starts once every topic has a subscriber
    or ``wait_subscribers_s`` has passed (with a warning naming the topics without one, unless
    the wait is 0: not waiting was asked for). The
    first message of each topic waits until every subscriber acknowledged it (the data path
    up, see :mod:`bha_advisor.ros.matching`), and play ends once the last ones are
    acknowledged, so a subscriber matched before the start receives every message, in order.
    A damaged bag plays its readable part and warns.

    Raises:
        BagError: the bag cannot be read, or a type is not available.
    """
    if rate <= 0.0:
        raise BagError(f"--rate {rate}: must be > 0")
    report = BagReadReport(str(bag))
    msgs = sorted(read_messages(bag, report, topics), key=lambda m: m.log_time_ns)
    if report.damage is not None:
        print(f"bha-advisor play: warning: {report.damage}; playing the {len(msgs)} messages read")
    stop = _stop_event()
    use_loopback_by_default()  # before the first DDS participant: sockets on 127.0.0.1
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bha_advisor_player")
    try:
        pubs = {}
        for m in msgs:
            if m.topic not in pubs:
                pubs[m.topic] = node.create_publisher(message_class(m.type_name), m.topic,
                                                      qos_for(m.type_name, m.channel_metadata))
        missing = wait_for_subscribers(pubs, wait_subscribers_s, stop=stop)
        if missing and wait_subscribers_s > 0.0 and not stop.is_set():  # 0: asked not to wait
            print(f"bha-advisor play: warning: {unmatched_message(missing, wait_subscribers_s)}; "
                  "playing anyway (a subscriber that joins later misses what was sent before)",
                  file=sys.stderr)
        if not msgs:
            return 0
        gate = DeliveryGate(ACK_TIMEOUT_S, stop=stop)
        t0_bag = msgs[0].log_time_ns
        t0 = time.monotonic()
        sent = 0
        shown = LiveProgress("played", bag_span_s=(msgs[-1].log_time_ns - t0_bag) / NS_PER_S, total=len(msgs),
                             enabled=progress)
        for m in msgs:
            # The waits for a first acknowledgement pause the timeline (a burst of what fell
            # due meanwhile would reorder the topics at the subscriber).
            due = t0 + gate.waited_s + (m.log_time_ns - t0_bag) / NS_PER_S / rate
            while not stop.is_set():
                delay = due - time.monotonic()
                if delay <= 0:
                    break
                time.sleep(min(delay, MAX_SLEEP_S))
            if stop.is_set():
                break
            gate.publish(pubs[m.topic], m.data)  # rclpy publishes serialized bytes as they are
            sent += 1
            shown.update(sent, (m.log_time_ns - t0_bag) / NS_PER_S)
        shown.close(sent, (msgs[sent - 1].log_time_ns - t0_bag) / NS_PER_S if sent else 0.0)
        # The tail reaches every reader before the node goes away (bounded: a reader that
        # never answers is reported, not waited for).
        late = [t for t, p in pubs.items() if not wait_acknowledged(p, ACK_TIMEOUT_S, stop=stop)]
        for topic in sorted(set(late) | set(gate.unconfirmed)):
            if not stop.is_set():
                print(f"bha-advisor play: warning: {topic}: a subscriber did not acknowledge the samples "
                      f"within {ACK_TIMEOUT_S:g} s", file=sys.stderr)
        return sent
    finally:
        node.destroy_node()  # type: ignore[no-untyped-call]  # rclpy: untyped
        try_shutdown()


def _matching_qos(node: Node, topic: str) -> QoSProfile:
    """Reliable if every publisher is; transient-local only if every publisher is."""
    infos = node.get_publishers_info_by_topic(topic)
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(depth=1000,  # type: ignore[no-untyped-call]  # rclpy: QoSProfile(**kwargs)
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def bag_file_name(out: str | Path) -> str:
    """The MCAP file of a recording in folder ``out``: ``<folder name>_0.mcap``, as rosbag2 names it."""
    return f"{Path(out).name}_0.mcap"


def record(topics: Iterable[str], out: str | Path, *, duration_s: float | None = None,
           flush_period_s: float = 1.0, discovery_timeout_s: float = 10.0,
           progress: bool | None = None) -> int:
    """Record topics into a rosbag2 bag folder until SIGINT/SIGTERM or ``duration_s``; returns count.

    ``out`` becomes a folder holding ``<name>_0.mcap`` and its ``metadata.yaml``; each topic's
    channel carries the QoS profiles its publishers offer (from the graph, as rosbag2 records
    them). Log time is the receive time (as rosbag2 does). The open chunk is flushed to disk
    every ``flush_period_s``, so a recorder killed with SIGKILL loses at most the last chunk:
    ``bha-advisor recover`` copies the rest into a clean bag.

    Raises:
        BagError: a topic's type cannot be found within the discovery timeout.
    """
    if not (math.isfinite(flush_period_s) and 0.0 < flush_period_s <= MAX_FLUSH_PERIOD_S):
        raise BagError(f"--flush-period {flush_period_s:g}: must be a number of seconds in "
                       f"(0, {MAX_FLUSH_PERIOD_S:g}]")
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise BagError(f"--duration {duration_s:g}: must be a finite number of seconds >= 0")
    wanted = [t if t.startswith("/") else f"/{t}" for t in topics]
    stop = _stop_event()
    use_loopback_by_default()  # before the first DDS participant: sockets on 127.0.0.1
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bha_advisor_recorder")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        types: dict[str, str] = {}
        end = time.monotonic() + discovery_timeout_s
        while len(types) < len(wanted) and time.monotonic() < end and not stop.is_set():
            for name, tlist in node.get_topic_names_and_types():
                if name in wanted and tlist:
                    types[name] = tlist[0]
            if len(types) < len(wanted):
                executor.spin_once(timeout_sec=DISCOVERY_POLL_S)
        missing = [t for t in wanted if t not in types]
        if missing:
            raise BagError(f"no publisher of {', '.join(missing)} found within {discovery_timeout_s:g} s")
        classes = {topic: message_class(type_name) for topic, type_name in types.items()}
        offered = {topic: [spec_of(i.qos_profile) for i in node.get_publishers_info_by_topic(topic)]
                   for topic in types}
        name = bag_file_name(out)
        # Only now, with every topic found: the bag grows in a temporary folder beside ``out``
        # and replaces it when the recording ends; ``out`` is untouched until then.
        with atomic_dir(out, (name, METADATA_NAME)) as tmp, \
                BagWriter(tmp / name, chunk_bytes=64 * 1024, qos=offered) as w:
            for topic, type_name in types.items():

                def on_raw(data: bytes, topic: str = topic, type_name: str = type_name) -> None:
                    w.write_raw(topic, type_name, data, time.time_ns())

                node.create_subscription(classes[topic], topic, on_raw, _matching_qos(node, topic), raw=True)
            node.create_timer(flush_period_s, w.flush_chunk)
            print(f"recording {', '.join(f'{t} ({types[t]})' for t in wanted)} into {out} "
                  f"(in progress: {w.partial}; recover it from there after a crash)", flush=True)
            stop_at = None if duration_s is None else time.monotonic() + duration_s
            shown = LiveProgress("recorded", enabled=progress)
            while not stop.is_set() and (stop_at is None or time.monotonic() < stop_at):
                executor.spin_once(timeout_sec=0.05)
                shown.update(w.count)
            # What DDS already took in (and acknowledged: no publisher sends it again) is written
            # too: spin while messages keep coming, for at most DRAIN_S.
            drain_end, before = time.monotonic() + DRAIN_S, -1
            while w.count != before and time.monotonic() < drain_end:
                before = w.count
                executor.spin_once(timeout_sec=DISCOVERY_POLL_S)
            shown.close(w.count)
            executor.shutdown()  # no callback may write while the bag is finished
            w.close()
            write_metadata(tmp, [name])
        return w.count
    finally:
        executor.shutdown()
        node.destroy_node()  # type: ignore[no-untyped-call]  # rclpy: untyped
        try_shutdown()
