"""A WITS0 rig simulator: serve a bag's inputs as a WITS Level 0 TCP stream (no ROS).

Each input message of the bag becomes one frame by the mapping (:func:`encode_sample`): WOB
with the bit depth in record 01, steering in the mapping's (custom) record, surveys in
record 07. Frames go out on the bag's timing scaled by ``rate``, to every client connected,
each through its own bounded queue (the bridge is a TCP client, as it is to a rig's EDR; a
rig aggregator feeds several): a client that stops reading is cut off with a log line and
never holds back the others, and connections beyond ``max_clients`` are refused with a
one-line message. The server binds 127.0.0.1 unless told otherwise.

Fault injection, deterministic for a seed, for tests of the receiving side:

- ``split``: each frame leaves in several TCP segments, cut at random bytes;
- ``garbage_every``: a garbage line (random bytes) before every n-th frame and an unknown
  code inside it;
- ``drop_every``: every n-th frame, half of it is sent, then the connections are closed; the
  frame is sent again, whole, to the next connection;
- ``null_every``: every n-th frame has a data value (not the time) replaced by ``-9999``.

A frame never loses its date and time, so the receiver stamps it with the WITS time and a
run is reproducible: :func:`build_units` gives the exact bytes, which a test can parse
offline.
"""

from __future__ import annotations

import itertools
import random
import selectors
import socket
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from bha_advisor.bag.bags import BagReadReport, read_messages
from bha_advisor.errors import BhaAdvisorError
from bha_advisor.msgs.messages import (
    STEERING_TYPE,
    SURVEY_TYPE,
    WOB_TYPE,
    steering_from_msg,
    survey_from_msg,
    wob_from_msg,
)
from bha_advisor.rig.wits import DATE_ITEM, TIME_ITEM, WitsFrame, WitsItem, WitsParser, serialize
from bha_advisor.rig.wits_map import Sample, WitsDecoder, WitsMap, encode_sample
from bha_advisor.units import NS_PER_S

T = TypeVar("T")

UNKNOWN_CODE = "9999"  # the code of the injected unknown item (record 99 is unused by the spec)
ACCEPT_POLL_S = 0.05  # s: the longest the selector waits, so the stop flag and due frames are seen
READ_CHUNK_BYTES = 65536
MAX_CLIENTS = 8  # clients served at once (a rig aggregator feeds a few: the bridge, a viewer, a logger)
LISTEN_BACKLOG = 64  # connections waiting to be accepted (or refused by name)
CLIENT_QUEUE_BYTES = 1 << 20  # bytes queued for one client at most: thousands of frames, minutes of a rig
LOW_WATER_BYTES = 64 * 1024  # the stream waits while every client has this much queued
CLIENT_SNDBUF_BYTES = 64 * 1024  # kernel send buffer per client: a client that stops reading shows soon
STALL_S = 30.0  # s: a client that takes no byte this long while data waits is cut off
REFUSAL = "wits-serve: refused: {n} clients connected, the limit (--max-clients {n})\r\n"
SPLIT_PAUSE_S = 0.001  # s of pause after the first piece of a split frame ...
SPLIT_PAUSE_EVERY = 8  # ... in every 8th frame (sleeps are coarse on a loaded machine)
CLOSE_DRAIN_S = 2.0  # s to wait for the client's close after ours
LOOPBACK = ("127.0.0.1", "::1", "localhost")


class ServeError(BhaAdvisorError):
    """The simulator cannot run: bad bag, bad options, or the address cannot be bound."""


def refuse_negative_counts(faults: object, names: Sequence[str], error: type[Exception]) -> None:
    """A rig simulator's fault counts (``every n-th``) are >= 0: else ``error`` naming the option.

    Raises:
        error: the first negative count, as ``--name-of-option VALUE: must be >= 0``.
    """
    for name in names:
        if getattr(faults, name) < 0:
            raise error(f"--{name.replace('_', '-')} {getattr(faults, name)}: must be >= 0")


@dataclass(frozen=True)
class Faults:
    """What to inject (0 = never). See the module docstring."""

    split: bool = False
    garbage_every: int = 0
    drop_every: int = 0
    null_every: int = 0
    seed: int = 1

    def __post_init__(self) -> None:
        refuse_negative_counts(self, ("garbage_every", "drop_every", "null_every"), ServeError)


@dataclass(frozen=True)
class Unit:
    """One frame on the wire, with what precedes it, and its due time (s of bag time)."""

    due_s: float
    data: bytes
    frame_start: int  # offset of the frame's '&&' in data


@dataclass
class ServeReport:
    frames_sent: int = 0  # units streamed (to every client connected at the time)
    connections: int = 0  # clients served
    drops: int = 0  # connections dropped on purpose (fault drop_every)
    bytes_received: int = 0  # heartbeat/request bytes the clients sent
    refused: int = 0  # connections refused beyond max_clients
    slow_clients: int = 0  # clients cut off for not reading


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


@dataclass
class _Client:
    """One connected client: its socket and its own bounded queue of bytes to send."""

    sock: socket.socket
    peer: str
    since: float  # monotonic time of the last byte it took (or of its connection)
    queue: deque[tuple[bytes, bool]] = field(default_factory=deque)  # (piece, pause after it)
    queued: int = 0  # bytes in the queue
    closing: bool = False  # close once the queue is sent (the stream ended or a drop fault)
    overflow: bool = False  # a frame did not fit in the queue: the client is cut off
    draining_until: float | None = None  # our FIN sent: wait until then for the client's

    def put(self, piece: bytes, pause: bool = False) -> None:
        if not self.queue:  # the stall clock runs only while data waits
            self.since = time.monotonic()
        self.queue.append((piece, pause))
        self.queued += len(piece)


class WitsServer:
    """A WITS0 TCP server of prepared units to several clients at once, as a rig aggregator.

    The units go out on the bag's timing (scaled by ``rate``) to every client connected, each
    through its own queue of at most ``queue_bytes``: a client that does not read is cut off
    with a log line when its queue is full, or when it has taken no byte for ``stall_s`` while
    data waited, and never holds back the others. The stream waits while no client is
    connected (the next one gets the frames from where it stopped), and between frames while
    every client's queue holds ``LOW_WATER_BYTES`` or more. At most ``max_clients`` are served;
    one more is refused with a one-line message (:data:`REFUSAL`) and closed. One thread, one
    selector, non-blocking sockets: nothing waits on a single client. A client that reads
    nothing is seen only once the kernel's buffers toward it are full (then its queue fills,
    or stalls): until then it holds a place.

    Raises:
        ServeError: the address cannot be bound, or a limit is not > 0.
    """

    def __init__(self, units: Sequence[Unit], host: str = "127.0.0.1", port: int = 0, rate: float = 1.0,
                 faults: Faults = Faults(), log: Callable[[str], None] = print, *,
                 max_clients: int = MAX_CLIENTS, queue_bytes: int = CLIENT_QUEUE_BYTES,
                 stall_s: float = STALL_S) -> None:
        if not rate > 0.0:
            raise ServeError(f"--rate {rate}: must be > 0")
        if max_clients < 1:
            raise ServeError(f"--max-clients {max_clients}: must be >= 1")
        if queue_bytes < LOW_WATER_BYTES or not stall_s > 0.0:
            raise ServeError(f"queue_bytes = {queue_bytes} (>= {LOW_WATER_BYTES}), stall_s = {stall_s} (> 0)")
        self.units = list(units)
        self.rate = rate
        self.faults = faults
        self.log = log
        self.max_clients = max_clients
        self.queue_bytes = queue_bytes
        self.stall_s = stall_s
        self._rng = random.Random(faults.seed + 1)
        self._splits = 0
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
            family, _, _, _, addr = infos[0]
            self.sock = socket.socket(family, socket.SOCK_STREAM)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind(addr)
            self.sock.listen(LISTEN_BACKLOG)
        except OSError as exc:
            raise ServeError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.sock.setblocking(False)
        self.report = ServeReport()
        self._clients: dict[int, _Client] = {}
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.sock, selectors.EVENT_READ)
        self._listening = True
        self._masks: dict[int, int] = {}

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    @property
    def clients(self) -> int:
        """Clients connected now."""
        return len(self._clients)

    def close(self) -> None:
        for c in list(self._clients.values()):
            self._forget(c)
        self._sel.close()
        self.sock.close()

    def serve(self, should_stop: Callable[[], bool] = lambda: False) -> ServeReport:
        """Serve every unit to the clients as they come; returns when all are sent (or on stop)."""
        idx = 0
        start = base_s = 0.0
        paused = True
        since_drop = 0
        try:
            while not should_stop():
                now = time.monotonic()
                live = [c for c in self._clients.values() if not c.closing]
                if idx >= len(self.units) and not self._clients:
                    break
                if not live:
                    paused = True
                elif idx < len(self.units):
                    if paused:  # the stream (re)starts now, from unit idx
                        start, base_s, paused = now, self.units[idx].due_s, False
                        since_drop = 0
                    while idx < len(self.units) and any(c.queued < LOW_WATER_BYTES for c in live):
                        u = self.units[idx]
                        if start + (u.due_s - base_s) / self.rate > now:
                            break
                        if self.faults.drop_every and since_drop >= self.faults.drop_every:
                            half = u.frame_start + (len(u.data) - u.frame_start) // 2
                            for c in live:
                                c.put(u.data[:half])
                                c.closing = True
                            self.report.drops += 1
                            self.log(f"fault: dropped the connection inside frame {idx + 1}")
                            break
                        pieces = self._pieces(u.data)
                        for c in live:
                            if c.queued + len(u.data) > self.queue_bytes:
                                c.overflow = True  # cut off by _step, never queued beyond the bound
                                continue
                            for piece, pause in pieces:
                                c.put(piece, pause)
                        idx += 1
                        since_drop += 1
                        self.report.frames_sent += 1
                if idx >= len(self.units) and self._listening:  # all sent: no new client, the rest flushed
                    self._sel.unregister(self.sock)
                    self._listening = False
                    for c in live:
                        c.closing = True
                waiting = paused or not any(c.queued < LOW_WATER_BYTES for c in live)
                self._step(idx, self._timeout(idx, start, base_s, waiting))
        finally:
            self.close()
        return self.report

    # -- internals ----------------------------------------------------------------------------

    def _timeout(self, idx: int, start: float, base_s: float, waiting: bool) -> float:
        """How long the selector may wait: until the next unit is due, unless the stream waits
        (no client, or every queue full enough): then a poll period, woken by any socket."""
        if waiting or idx >= len(self.units):
            return ACCEPT_POLL_S
        due = start + (self.units[idx].due_s - base_s) / self.rate - time.monotonic()
        return min(max(due, 0.0), ACCEPT_POLL_S)

    def _pieces(self, data: bytes) -> list[tuple[bytes, bool]]:
        """The frame as sent: whole, or (fault ``split``) in pieces cut at random bytes."""
        if not self.faults.split or len(data) < 4:
            return [(data, False)]
        cuts = sorted(self._rng.sample(range(1, len(data)), k=min(3, len(data) - 1)))
        self._splits += 1
        bounds = [0, *cuts, len(data)]
        pause = self._splits % SPLIT_PAUSE_EVERY == 0  # now and then, the reader sees a part alone
        return [(data[a:b], pause and k == 0) for k, (a, b) in enumerate(itertools.pairwise(bounds))]

    def _step(self, idx: int, timeout_s: float) -> None:
        """One round of the selector: accept, read what clients sent, send what they can take."""
        for c in self._clients.values():
            mask = selectors.EVENT_READ | (selectors.EVENT_WRITE if c.queue else 0)
            if self._masks.get(c.sock.fileno()) != mask:
                self._sel.modify(c.sock, mask)
                self._masks[c.sock.fileno()] = mask
        for key, events in self._sel.select(timeout_s):
            if key.fileobj is self.sock:
                self._accept(idx)
                continue
            client = self._clients.get(key.fd)
            if client is None:
                continue
            if events & selectors.EVENT_READ:
                self._read(client)
            if events & selectors.EVENT_WRITE and key.fd in self._clients:
                self._write(client)
        now = time.monotonic()
        for c in list(self._clients.values()):
            if c.draining_until is not None:
                if now >= c.draining_until:
                    self._forget(c)
            elif c.overflow:
                self.log(f"client {c.peer}: its {self.queue_bytes}-byte queue is full, {c.queued} bytes "
                         "waiting (not reading): disconnected")
                self.report.slow_clients += 1
                self._forget(c)
            elif c.queue and now - c.since > self.stall_s:
                self.log(f"client {c.peer}: took no byte for {self.stall_s:g} s with {c.queued} bytes "
                         "waiting (not reading): disconnected")
                self.report.slow_clients += 1
                self._forget(c)
            elif c.closing and not c.queue:
                self._finish(c)

    def _accept(self, idx: int) -> None:
        for _ in range(LISTEN_BACKLOG):  # every connection waiting, without blocking
            try:
                conn, addr = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:  # e.g. out of descriptors: the others are still served
                self.log(f"cannot accept a connection: {exc.strerror or exc}")
                return
            peer = f"{addr[0]}:{addr[1]}"
            conn.setblocking(False)
            if len(self._clients) >= self.max_clients:
                self.report.refused += 1
                self.log(f"client {peer} refused: {len(self._clients)} clients connected, the limit")
                try:
                    conn.send(REFUSAL.format(n=self.max_clients).encode("ascii"))
                except OSError:
                    pass
                conn.close()
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, CLIENT_SNDBUF_BYTES)
            c = _Client(conn, peer, time.monotonic())
            self._clients[conn.fileno()] = c
            self._sel.register(conn, selectors.EVENT_READ)
            self._masks[conn.fileno()] = selectors.EVENT_READ
            self.report.connections += 1
            self.log(f"client {peer} connected ({len(self._clients)} of at most {self.max_clients}); "
                     f"from frame {min(idx + 1, len(self.units))} of {len(self.units)}")

    def _socket_call(self, c: _Client, call: Callable[[], T]) -> T | None:
        """One non-blocking socket call of a client: its result, or None when it would block or
        failed (the client is then lost: logged and forgotten)."""
        try:
            return call()
        except (BlockingIOError, InterruptedError):
            return None
        except OSError as exc:
            self.log(f"client {c.peer} lost: {exc.strerror or exc}")
            self._forget(c)
            return None

    def _read(self, c: _Client) -> None:
        """Count what the client sent (heartbeats); its close ends its connection."""
        data = self._socket_call(c, lambda: c.sock.recv(READ_CHUNK_BYTES))
        if data is None:
            return
        if not data:
            if c.draining_until is None:
                self.log(f"client {c.peer} closed the connection")
            self._forget(c)
            return
        self.report.bytes_received += len(data)

    def _write(self, c: _Client) -> None:
        while c.queue:
            piece, pause = c.queue[0]
            n = self._socket_call(c, lambda: c.sock.send(piece))  # noqa: B023 (called at once)
            if n is None:
                return
            c.since = time.monotonic()
            c.queued -= n
            if n < len(piece):
                c.queue[0] = (piece[n:], pause)
                return
            c.queue.popleft()
            if pause:
                time.sleep(SPLIT_PAUSE_S)

    def _finish(self, c: _Client) -> None:
        """Close gracefully: our FIN after all data, then wait (bounded) for the client's."""
        try:
            c.sock.shutdown(socket.SHUT_WR)
        except OSError:
            self._forget(c)
            return
        c.draining_until = time.monotonic() + CLOSE_DRAIN_S

    def _forget(self, c: _Client) -> None:
        fd = c.sock.fileno()
        self._clients.pop(fd, None)
        self._masks.pop(fd, None)
        try:
            self._sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()


def is_loopback(host: str) -> bool:
    return host in LOOPBACK or host.startswith("127.")
