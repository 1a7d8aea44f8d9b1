"""A WITS0 rig simulator: serve a bag's inputs as a WITS Level 0 TCP stream (no ROS).

Each input message of the bag becomes one frame by the mapping (:func:`encode_sample`): WOB
with the bit depth in record 01, steering in the mapping's (custom) record, surveys in
record 07. Frames go out on the bag's timing scaled by ``rate``, to one client at a time
(the bridge is a TCP client, as it is to a rig's EDR). The server binds 127.0.0.1 unless told
otherwise.

Fault injection, deterministic for a seed, for tests of the receiving side:

- ``split``: each frame leaves in several TCP segments, cut at random bytes;
- ``garbage_every``: a garbage line (random bytes) before every n-th frame and an unknown
  code inside it;
- ``drop_every``: every n-th frame, half of it is sent, then the connection is closed; the
  frame is sent again, whole, to the next connection;
- ``null_every``: every n-th frame has a data value (not the time) replaced by ``-9999``.

A frame never loses its date and time, so the receiver stamps it with the WITS time and a
run is reproducible: :func:`build_units` gives the exact bytes, which a test can parse
offline.
"""

from __future__ import annotations

import random
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bha_advisor.errors import BhaAdvisorError
from bha_advisor.io.bags import BagReadReport, read_messages
from bha_advisor.io.messages import (
    STEERING_TYPE,
    SURVEY_TYPE,
    WOB_TYPE,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.io.wits import DATE_ITEM, TIME_ITEM, WitsFrame, WitsItem, WitsParser, serialize
from bha_advisor.io.wits_map import Sample, WitsDecoder, WitsMap, encode_sample
from bha_advisor.units import NS_PER_S

UNKNOWN_CODE = "9999"  # the code of the injected unknown item (record 99 is unused by the spec)
ACCEPT_POLL_S = 0.2  # s between checks of the stop flag while waiting for a client
SEND_SLICE_S = 0.05  # s: the longest sleep between frames, so incoming bytes are drained
SPLIT_PAUSE_S = 0.001  # s of pause after the first piece of a split frame ...
SPLIT_PAUSE_EVERY = 8  # ... in every 8th frame (sleeps are coarse on a loaded machine)
CLOSE_DRAIN_S = 2.0  # s to wait for the client's close after ours
LOOPBACK = ("127.0.0.1", "::1", "localhost")


class ServeError(BhaAdvisorError):
    """The simulator cannot run: bad bag, bad options, or the address cannot be bound."""


@dataclass(frozen=True)
class Faults:
    """What to inject (0 = never). See the module docstring."""

    split: bool = False
    garbage_every: int = 0
    drop_every: int = 0
    null_every: int = 0
    seed: int = 1

    def __post_init__(self) -> None:
        for name in ("garbage_every", "drop_every", "null_every"):
            if getattr(self, name) < 0:
                raise ServeError(f"--{name.replace('_', '-')} {getattr(self, name)}: must be >= 0")


@dataclass(frozen=True)
class Unit:
    """One frame on the wire, with what precedes it, and its due time (s of bag time)."""

    due_s: float
    data: bytes
    frame_start: int  # offset of the frame's '&&' in data


@dataclass
class ServeReport:
    frames_sent: int = 0
    connections: int = 0
    drops: int = 0
    bytes_received: int = 0  # heartbeat/request bytes the client sent


def samples_from_bag(path: str | Path, report: BagReadReport | None = None) -> list[Sample]:
    """The bag's WOB, steering and survey samples in log-time order (of a damaged bag: the
    readable part, with ``report.damage`` saying where it ends).

    Raises:
        ServeError: the bag is damaged before its first input, or holds no inputs.
        BagError: the file is not a readable MCAP bag.
    """
    convert: dict[str, Callable[[Any], Sample]] = {WOB_TYPE: wob_from_msg, STEERING_TYPE: steering_from_msg,
                                                   SURVEY_TYPE: survey_from_msg}
    report = report or BagReadReport(str(path))
    msgs = [m for m in read_messages(path, report) if m.type_name in convert]
    if not msgs:
        raise ServeError(f"{path}: no WOB, steering or survey messages"
                         + (f" ({report.damage})" if report.damage else ""))
    msgs.sort(key=lambda m: m.log_time_ns)
    return [convert[m.type_name](m.decode()) for m in msgs]


def _garbage_line(rng: random.Random) -> bytes:
    alphabet = bytes(b for b in range(256) if b not in b"\r\n&!")
    return bytes(rng.choice(alphabet) for _ in range(rng.randint(1, 60))) + b"\r\n"


def build_units(samples: Sequence[Sample], wits_map: WitsMap, force_max_n: float,
                faults: Faults = Faults()) -> list[Unit]:
    """The wire bytes of every sample, with the data-level faults (garbage, nulls) applied.

    Raises:
        ServeError: a sample cannot be encoded (a stamp outside 1970-2069, a non-finite value).
    """
    rng = random.Random(faults.seed)
    if not samples:
        return []
    t0 = samples[0].stamp_ns
    units = []
    for k, s in enumerate(samples, start=1):
        try:
            items = list(encode_sample(s, wits_map, force_max_n).items)
        except ValueError as exc:
            raise ServeError(f"sample {k} ({type(s).__name__}): {exc}") from None
        prefix = b""
        if faults.null_every and k % faults.null_every == 0:
            data_idx = [i for i, it in enumerate(items)
                        if it.code[2:] not in (DATE_ITEM, TIME_ITEM) and it.value is not None]
            if data_idx:
                i = rng.choice(data_idx)
                items[i] = WitsItem(items[i].code, None)
        if faults.garbage_every and k % faults.garbage_every == 0:
            prefix = _garbage_line(rng)
            items.insert(rng.randint(0, len(items)), WitsItem(UNKNOWN_CODE, float(rng.randint(0, 99))))
        try:
            frame = serialize(items)
        except ValueError as exc:
            raise ServeError(f"sample {k} ({type(s).__name__}): {exc}") from None
        units.append(Unit((s.stamp_ns - t0) / NS_PER_S, prefix + frame, len(prefix)))
    return units


def decode_units(units: Sequence[Unit], wits_map: WitsMap, force_max_n: float) -> list[Sample]:
    """What a receiver makes of these units offline: the codec and the mapping, no socket.

    Every unit is whole here; a frame cut by a dropped connection is sent again whole, so a
    live receiver gets the same frames.
    """
    parser = WitsParser(wits_map.known)
    decoder = WitsDecoder(wits_map, force_max_n)
    out: list[Sample] = []
    for u in units:
        for e in parser.feed(u.data):
            if isinstance(e, WitsFrame):
                out += decoder.decode(e)
    return out


class WitsServer:
    """A one-client-at-a-time WITS0 TCP server of prepared units.

    Raises:
        ServeError: the address cannot be bound, or the rate is not > 0.
    """

    def __init__(self, units: Sequence[Unit], host: str = "127.0.0.1", port: int = 0, rate: float = 1.0,
                 faults: Faults = Faults(), log: Callable[[str], None] = print) -> None:
        if not rate > 0.0:
            raise ServeError(f"--rate {rate}: must be > 0")
        self.units = list(units)
        self.rate = rate
        self.faults = faults
        self.log = log
        self._rng = random.Random(faults.seed + 1)
        self._splits = 0
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
            family, _, _, _, addr = infos[0]
            self.sock = socket.socket(family, socket.SOCK_STREAM)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind(addr)
            self.sock.listen(1)
        except OSError as exc:
            raise ServeError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.sock.settimeout(ACCEPT_POLL_S)
        self.report = ServeReport()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def close(self) -> None:
        self.sock.close()

    def serve(self, should_stop: Callable[[], bool] = lambda: False) -> ServeReport:
        """Serve every unit, reconnecting clients as they come; returns when all are sent."""
        idx = 0
        try:
            while idx < len(self.units) and not should_stop():
                try:
                    conn, peer = self.sock.accept()
                except TimeoutError:
                    continue
                self.report.connections += 1
                self.log(f"client {peer[0]}:{peer[1]} connected; from frame {idx + 1} of {len(self.units)}")
                idx = self._stream(conn, idx, should_stop)
        finally:
            self.close()
        return self.report

    def _stream(self, conn: socket.socket, idx: int, should_stop: Callable[[], bool]) -> int:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(SEND_SLICE_S)
        start = time.monotonic()
        base_s = self.units[idx].due_s
        since_drop = 0
        try:
            while idx < len(self.units) and not should_stop():
                u = self.units[idx]
                due = start + (u.due_s - base_s) / self.rate
                while not should_stop():
                    self._drain(conn)
                    delay = due - time.monotonic()
                    if delay <= 0:
                        break
                    time.sleep(min(delay, SEND_SLICE_S))
                if self.faults.drop_every and since_drop >= self.faults.drop_every:
                    half = u.frame_start + (len(u.data) - u.frame_start) // 2
                    conn.sendall(u.data[:half])
                    self.report.drops += 1
                    self.log(f"fault: dropped the connection inside frame {idx + 1}")
                    self._close(conn)
                    return idx
                self._send(conn, u.data)
                idx += 1
                since_drop += 1
                self.report.frames_sent += 1
            self._close(conn)
        except OSError as exc:
            self.log(f"client lost: {exc}; frame {idx + 1} will be sent to the next client")
            conn.close()
        return idx

    def _send(self, conn: socket.socket, data: bytes) -> None:
        if not self.faults.split or len(data) < 4:
            conn.sendall(data)
            return
        cuts = sorted(self._rng.sample(range(1, len(data)), k=min(3, len(data) - 1)))
        self._splits += 1
        prev = 0
        for c in [*cuts, len(data)]:
            conn.sendall(data[prev:c])  # TCP_NODELAY: each piece leaves as its own segment
            if prev == 0 and self._splits % SPLIT_PAUSE_EVERY == 0:
                time.sleep(SPLIT_PAUSE_S)  # now and then, make sure the reader sees a part alone
            prev = c

    def _drain(self, conn: socket.socket) -> None:
        """Read and count what the client sent (heartbeats), without blocking."""
        conn.setblocking(False)
        try:
            while True:
                data = conn.recv(65536)
                if not data:
                    break
                self.report.bytes_received += len(data)
        except (BlockingIOError, InterruptedError):
            pass
        finally:
            conn.settimeout(SEND_SLICE_S)

    def _close(self, conn: socket.socket) -> None:
        """Close gracefully: our FIN after all data, then wait (bounded) for the client's."""
        try:
            conn.shutdown(socket.SHUT_WR)
            end = time.monotonic() + CLOSE_DRAIN_S
            while time.monotonic() < end:
                try:
                    data = conn.recv(65536)
                except TimeoutError:
                    continue
                if not data:
                    break
                self.report.bytes_received += len(data)
        except OSError:
            pass
        finally:
            conn.close()


def is_loopback(host: str) -> bool:
    return host in LOOPBACK or host.startswith("127.")
