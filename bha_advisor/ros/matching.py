"""Waiting until a publisher's samples reach its subscribers: the graph match, then the data path.

A DDS writer counts a reader as matched (``Publisher.get_subscription_count``) once it has
discovered the reader; the reader's own side of the match, without which it drops the writer's
samples, completes a moment later (tens of milliseconds on an idle machine, more under load).
A reliable writer repairs what the reader dropped meanwhile, but only after a heartbeat round
trip, so those samples arrive after later samples of other topics that were already flowing; and
what a volatile writer published before its own side matched never reaches that reader. Two
waits close that gap:

- :func:`wait_for_subscribers`: every publisher has a matched subscription (the graph);
- :class:`DeliveryGate`: a publisher's first sample is acknowledged by every matched reader
  before the next sample is published (the data path, proven end to end), so nothing sent
  after it can be dropped or overtake it.

Both are bounded; the caller says what a timeout means (a warning for ``play`` and the WITS
bridge, which carry on, a failure for a test).

Limit (measured): at load 10+, a subscriber stopped (SIGSTOP) right after the graph showed the
match, before it had answered the writer once, still let the first sample count as
acknowledged; stopped after its first answer, it held the gate until the timeout. The gate
proves the path of every reader that has answered; a reader still completing its side gets
the sample by the reliable protocol's repair, later.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from rclpy.duration import Duration
from rclpy.publisher import Publisher

from bha_advisor.units import NS_PER_S

MATCH_POLL_S = 0.02  # s between looks at the graph while waiting for subscribers
ACK_SLICE_S = 0.05  # s: the longest single wait for acknowledgements, so a stop request is seen

Spin = Callable[[float], None]  # runs the caller's executor for up to this many seconds


def wait_for_subscribers(publishers: Mapping[str, Publisher], timeout_s: float, *, min_count: int = 1,
                         stop: threading.Event | None = None, spin: Spin | None = None) -> list[str]:
    """Wait until every publisher has at least ``min_count`` matched subscriptions.

    Returns the names (the mapping's keys) of those that still have fewer when ``timeout_s``
    passes or ``stop`` is set: empty when all are matched. ``spin`` (if given) runs the caller's
    executor between looks; otherwise the wait sleeps.
    """
    end = time.monotonic() + timeout_s
    while True:
        missing = [name for name, p in publishers.items() if p.get_subscription_count() < min_count]
        if not missing or time.monotonic() >= end or (stop is not None and stop.is_set()):
            return missing
        if spin is not None:
            spin(MATCH_POLL_S)
        else:
            time.sleep(MATCH_POLL_S)


def unmatched_message(missing: list[str], timeout_s: float) -> str:
    """The one-line report of :func:`wait_for_subscribers`'s timeout."""
    return f"no subscriber matched {', '.join(missing)} within {timeout_s:g} s"


def wait_acknowledged(publisher: Publisher, timeout_s: float, *, stop: threading.Event | None = None) -> bool:
    """Wait until every sample the publisher sent is acknowledged by every matched reader.

    True at once for a best-effort publisher or one without matched readers. False if
    ``timeout_s`` passes (or ``stop`` is set) first. rmw waits in slices of ACK_SLICE_S; the
    caller's executor does not run meanwhile (what its subscriptions receive waits in their
    queues).
    """
    end = time.monotonic() + timeout_s
    while True:
        remaining = end - time.monotonic()
        slice_s = max(0.0, min(ACK_SLICE_S, remaining))
        if publisher.wait_for_all_acked(Duration(nanoseconds=int(slice_s * NS_PER_S))):
            return True
        if remaining <= 0.0 or (stop is not None and stop.is_set()):
            return False


class DeliveryGate:
    """Publishes through its publishers; each one's first sample that a reader acknowledges opens it.

    Until a publisher has a matched reader that acknowledged one of its samples, each publish
    waits (up to ``timeout_s``) for every matched reader's acknowledgement; afterwards publishing
    is plain. A publisher whose first acknowledgement times out is named in ``unconfirmed`` and
    published through without waiting again, so a reader that never answers (a process killed
    without leaving the graph, until its lease expires) costs one timeout, not one per sample.
    """

    def __init__(self, timeout_s: float, *, stop: threading.Event | None = None) -> None:
        self.timeout_s = timeout_s
        self._stop = stop
        self._open: set[int] = set()
        self.unconfirmed: list[str] = []
        self.waited_s = 0.0  # s spent waiting for acknowledgements so far

    def is_open(self, publisher: Publisher) -> bool:
        """Whether this publisher's samples go out without waiting."""
        return id(publisher) in self._open

    def publish(self, publisher: Publisher, msg: Any) -> bool:
        """Publish ``msg``; False only when this sample's acknowledgement timed out."""
        publisher.publish(msg)
        key = id(publisher)
        if key in self._open:
            return True
        readers = publisher.get_subscription_count()
        t0 = time.monotonic()
        acknowledged = wait_acknowledged(publisher, self.timeout_s, stop=self._stop)
        self.waited_s += time.monotonic() - t0
        if acknowledged:
            if readers > 0:
                self._open.add(key)
            return True
        self._open.add(key)
        self.unconfirmed.append(publisher.topic_name)
        return False
