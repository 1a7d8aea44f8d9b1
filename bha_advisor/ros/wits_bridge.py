"""The ``bha_advisor_wits_bridge`` node: a rig's WITS Level 0 stream in, the advisor's inputs out.

It reads WITS0 from a TCP server (the usual EDR set-up; the node is the client), a serial
port (``pyserial``, 8N1) or a file / stdin, all through the one bounded parser of
:mod:`bha_advisor.rig.wits`. Frames become samples by the mapping file
(:mod:`bha_advisor.rig.wits_map`) and are published on ``wob``, ``rss_command`` and ``survey``
with the advisor's QoS, stamped with the WITS time (else the receive time), in SI units.
Surveys are published when a new survey depth arrives. A frame is applied only when it is
complete (its ``!!`` arrived): one cut by a lost link is dropped, never half-published. A sample
outside the advisor's input ranges (:mod:`bha_advisor.twin.limits`: a WOB that is inf N, a
negative bit depth, a survey at md 1e308 or 200 deg inclination) is dropped by name, logged and
counted (``dropped.*`` and ``last_dropped`` on ``/diagnostics``, WARN in the period it happened).
A ``wits.*`` parameter the bridge does not declare (a typo) is refused at start-up by name.

The TCP client reconnects with exponential backoff and can send a periodic heartbeat or
request frame (some EDRs stream only while asked). ``/diagnostics`` says, at 1 Hz, whether
the link is up, frames per second, garbled frames, unknown codes and the age of the last
frame; a lost link is WARN, and ERROR once it has been down for ``wits.error_after_s``.
Nothing the stream contains stops the node: bad bytes are counted, not raised.
Its DDS sockets are on 127.0.0.1 (the loopback profile of :mod:`bha_advisor.ros.dds`, applied by
:func:`main` as the advisor node's does) unless ``BHA_ADVISOR_DDS=network``.
"""

from __future__ import annotations

import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Protocol

from rclpy.context import Context
from rclpy.parameter import Parameter

from bha_advisor.params.table import ParameterError
from bha_advisor.rig.wits import Garbled, WitsFrame, WitsItem, WitsParser, parse_value, serialize
from bha_advisor.rig.wits_map import DEFAULT_MAP_FILE, WitsDecoder, load_map
from bha_advisor.ros.matching import unmatched_message
from bha_advisor.ros.rig_source import (
    ERROR,
    MATCH_WAIT_S,
    OK,
    SAMPLE_PARAMS,
    WARN,
    WARN_THROTTLE_S,
    BridgeParam,
    RigBridge,
    run_bridge,
)

NODE_NAME = "bha_advisor_wits_bridge"
DIAGNOSTIC_NAME = "bha_advisor: wits bridge"
STOP_WAIT_S = 5.0  # s the reader thread gets to end at stop
READ_TIMEOUT_S = 0.1  # s: the longest a blocking read waits, so a stop request is seen quickly
READ_CHUNK_BYTES = 65536
SOURCES = ("tcp", "serial", "file")


BRIDGE_PARAMS: tuple[BridgeParam, ...] = (
    BridgeParam("wits.source", "tcp", "where the WITS0 stream comes from: tcp, serial or file"),
    BridgeParam("wits.host", "127.0.0.1", "WITS0 TCP server (the rig's EDR) to connect to"),
    BridgeParam("wits.port", 5000, "WITS0 TCP port (no standard one: ask the rig)", 1, 65535),
    BridgeParam("wits.map_file", "", "WITS code mapping YAML (empty: the shipped default)"),
    BridgeParam("wits.connect_timeout_s", 5.0, "TCP connect timeout [s]", 0.01, 600.0),
    BridgeParam("wits.reconnect_min_s", 0.5, "first reconnect delay; doubles per failure [s]", 0.01, 600.0),
    BridgeParam("wits.reconnect_max_s", 30.0, "longest reconnect delay [s]", 0.01, 3600.0),
    BridgeParam("wits.heartbeat_period_s", 0.0, "send the heartbeat frame this often (0: never) [s]",
                0.0, 3600.0),
    BridgeParam("wits.heartbeat_items", "0111-9999", "items of the heartbeat/request frame, comma-separated"),
    BridgeParam("wits.error_after_s", 30.0, "link down this long: ERROR (before: WARN) [s]", 0.0, 86400.0),
    BridgeParam("wits.stale_after_s", 10.0, "no frame this long while connected: WARN [s]", 0.01, 86400.0),
    BridgeParam("wits.serial_port", "/dev/ttyUSB0", "serial device (wits.source serial)"),
    BridgeParam("wits.baud", 9600, "serial speed, 8N1 [baud]", 50, 4_000_000),
    BridgeParam("wits.file", "-", "file to read (wits.source file; '-' is stdin)"),
    *SAMPLE_PARAMS,
)
WITS_PREFIX = "wits."
DROP_KINDS = ("wob", "steering", "survey")


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge's settings, read once from its parameters."""

    source: str
    host: str
    port: int
    map_file: Path
    connect_timeout_s: float
    reconnect_min_s: float
    reconnect_max_s: float
    heartbeat_period_s: float
    heartbeat: bytes
    error_after_s: float
    stale_after_s: float
    serial_port: str
    baud: int
    file: str
    force_max_n: float


def heartbeat_frame(items_text: str) -> bytes:
    """The heartbeat frame of comma-separated ``RRIIvalue`` items, e.g. ``0111-9999``.

    Raises:
        ParameterError: an item is not ``RRII`` followed by a number.
    """
    items = []
    for part in (p.strip() for p in items_text.split(",")):
        if not part:
            continue
        try:
            if len(part) < 5 or not part[:4].isdigit():
                raise ValueError(part)
            items.append(WitsItem(part[:4], parse_value(part[4:])))
        except ValueError:
            raise ParameterError("wits.heartbeat_items", items_text,
                                 f"item {part!r} is not RRII followed by a number") from None
    if not items:
        raise ParameterError("wits.heartbeat_items", items_text, "needs at least one item")
    return serialize(items)


class Link(Protocol):
    """One open byte stream: read returns b'' at its end, None when nothing came in time."""

    def read(self) -> bytes | None: ...
    def write(self, data: bytes) -> None: ...
    def close(self) -> None: ...


class TcpLink:
    def __init__(self, host: str, port: int, timeout_s: float) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        self.sock.settimeout(READ_TIMEOUT_S)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def read(self) -> bytes | None:
        try:
            return self.sock.recv(READ_CHUNK_BYTES)
        except TimeoutError:
            return None

    def write(self, data: bytes) -> None:
        self.sock.sendall(data)

    def close(self) -> None:
        self.sock.close()


class SerialLink:
    def __init__(self, port: str, baud: int) -> None:
        try:
            import serial  # type: ignore[import-untyped]  # pyserial: optional, only for this source
        except ImportError:
            raise OSError("wits.source serial needs pyserial: pip install 'bha_advisor[serial]'") from None
        self.port = serial.Serial(port, baudrate=baud, bytesize=8, parity="N", stopbits=1,
                                  timeout=READ_TIMEOUT_S)

    def read(self) -> bytes | None:
        data = bytes(self.port.read(READ_CHUNK_BYTES))  # returns after the timeout with what came
        return data or None

    def write(self, data: bytes) -> None:
        self.port.write(data)

    def close(self) -> None:
        self.port.close()


class FileLink:
    def __init__(self, path: str) -> None:
        self.fh: BinaryIO = sys.stdin.buffer if path == "-" else open(path, "rb")
        self.path = path

    def read(self) -> bytes | None:
        if hasattr(self.fh, "read1"):  # whatever is there, without waiting for a full chunk
            return bytes(self.fh.read1(READ_CHUNK_BYTES))
        return self.fh.read(READ_CHUNK_BYTES)

    def write(self, data: bytes) -> None:  # a file takes no requests
        pass

    def close(self) -> None:
        if self.path != "-":
            self.fh.close()


class WitsBridge(RigBridge):
    """The bridge node. Raises ParameterError/ConfigError at construction for bad settings."""

    def __init__(self, *, context: Context | None = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Parameter] | None = None,
                 argv: Sequence[str] | None = None) -> None:
        """``argv``: the process arguments rclpy was initialised with (default ``sys.argv``),
        searched with ``cli_args`` for params files and ``-p`` names to check."""
        super().__init__(NODE_NAME, BRIDGE_PARAMS, WITS_PREFIX, context=context, cli_args=cli_args,
                         parameter_overrides=parameter_overrides, argv=argv,
                         lossless=True)  # a stalled bridge holds the rig back through TCP
        self.cfg = self._read_config()
        wits_map = load_map(self.cfg.map_file)
        self.parser = WitsParser(wits_map.known)
        self.decoder = WitsDecoder(wits_map, self.cfg.force_max_n)
        self.ended = False  # a file source reached its end
        self.open_failed = False  # ... or could not be opened
        self._last_frame: float | None = None
        self._diag_frames = 0
        self._diag_drops = 0  # samples dropped out of range since the last diagnostics
        self._diag_t = time.monotonic()
        self.start_worker(self._run, "wits-reader", STOP_WAIT_S)
        where = (f"{self.cfg.host}:{self.cfg.port}" if self.cfg.source == "tcp" else
                 self.cfg.serial_port if self.cfg.source == "serial" else self.cfg.file)
        self.get_logger().info(f"reading WITS0 from {self.cfg.source} {where}, mapping {wits_map.source}")  # type: ignore[no-untyped-call]

    def _read_config(self) -> BridgeConfig:
        def v(name: str) -> Any:
            return self.get_parameter(name).value

        source = str(v("wits.source"))
        if source not in SOURCES:
            raise ParameterError("wits.source", source, "must be one of " + ", ".join(SOURCES))
        lo, hi = float(v("wits.reconnect_min_s")), float(v("wits.reconnect_max_s"))
        if lo > hi:
            raise ParameterError("wits.reconnect_min_s", lo, f"must not exceed wits.reconnect_max_s = {hi}")
        map_file = str(v("wits.map_file")) or str(DEFAULT_MAP_FILE)
        return BridgeConfig(source, str(v("wits.host")), int(v("wits.port")), Path(map_file),
                            float(v("wits.connect_timeout_s")), lo, hi, float(v("wits.heartbeat_period_s")),
                            heartbeat_frame(str(v("wits.heartbeat_items"))), float(v("wits.error_after_s")),
                            float(v("wits.stale_after_s")), str(v("wits.serial_port")), int(v("wits.baud")),
                            str(v("wits.file")), float(v("actuator.force_max_n")))

    # -- the reader thread --------------------------------------------------------------------

    def _open(self) -> Link:
        c = self.cfg
        if c.source == "tcp":
            return TcpLink(c.host, c.port, c.connect_timeout_s)
        if c.source == "serial":
            return SerialLink(c.serial_port, c.baud)
        return FileLink(c.file)

    def _run(self) -> None:
        missing = self._pubs.wait_for_subscribers(self._stop)  # connect once the inputs have subscribers
        if missing and not self._stop.is_set():
            self.get_logger().warn(f"{unmatched_message(missing, MATCH_WAIT_S)}; reading the rig anyway")  # type: ignore[no-untyped-call]
        backoff = self.cfg.reconnect_min_s
        while not self._stop.is_set():
            try:
                link = self._open()
            except (OSError, ValueError) as exc:  # pyserial raises SerialException (an OSError)
                self.note_error(f"cannot open the WITS source: {exc}")
                if self.cfg.source == "file":
                    self.open_failed = True
                    self.ended = True
                    return
                self._stop.wait(backoff)
                backoff = min(2.0 * backoff, self.cfg.reconnect_max_s)
                continue
            backoff = self.cfg.reconnect_min_s
            self._set_connected(True)
            try:
                self._pump(link)
            except OSError as exc:
                self.note_error(f"WITS link lost: {exc}")
            except Exception as exc:  # never let the reader die: count and go on
                self.note_error(f"unexpected error in the WITS reader: {exc!r}")
            finally:
                link.close()
                with self._lock:
                    self.parser.reset()
                self._set_connected(False)
            if self.cfg.source == "file":
                self.ended = True
                self.get_logger().info("the WITS file ended")  # type: ignore[no-untyped-call]
                return
            if not self._stop.is_set():
                self.reconnects += 1
                self._stop.wait(backoff)

    def _pump(self, link: Link) -> None:
        next_beat = time.monotonic() if self.cfg.heartbeat_period_s > 0 else float("inf")
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_beat:
                link.write(self.cfg.heartbeat)
                next_beat = now + self.cfg.heartbeat_period_s
            data = link.read()
            if data is None:
                continue
            if not data:
                if self.cfg.source != "file":
                    self.note_error("the WITS server closed the connection")
                return
            self.feed(data, time.time_ns())

    def feed(self, data: bytes, receive_ns: int) -> None:
        """Parse bytes and publish what they complete (the reader thread calls this)."""
        with self._lock:
            events = self.parser.feed(data, receive_ns)
        for e in events:
            if isinstance(e, Garbled):
                self.get_logger().warn(f"garbled WITS frame dropped: {e.reason}",  # type: ignore[no-untyped-call]
                                       throttle_duration_sec=WARN_THROTTLE_S)
                continue
            self._on_frame(e)

    def _on_frame(self, frame: WitsFrame) -> None:
        self._last_frame = time.monotonic()
        self._diag_frames += 1
        samples, drops = self.decoder.decode_frame(frame)
        for d in drops:
            self._diag_drops += 1
            self.get_logger().warn(d.reason, throttle_duration_sec=WARN_THROTTLE_S)  # type: ignore[no-untyped-call]
        self.publish_samples(samples)

    @property
    def publish_errors(self) -> int:
        return self._pubs.errors

    def _set_connected(self, up: bool) -> None:
        self.connected = up
        self._down_since = None if up else time.monotonic()
        self.publish_diagnostics()

    # -- diagnostics ----------------------------------------------------------------------------

    def status(self) -> tuple[int, str]:
        """(level, message) of the link now."""
        now = time.monotonic()
        if self.ended:
            return (ERROR, self.last_error) if self.open_failed else (OK, "WITS file read to its end")
        if not self.connected:
            return self.link_down_status("WITS", self.cfg.error_after_s)
        if self._last_frame is None or now - self._last_frame > self.cfg.stale_after_s:
            return WARN, "connected, no WITS frame for " + (
                "ever" if self._last_frame is None else f"{now - self._last_frame:.1f} s")
        return OK, "connected, WITS frames arriving"

    def publish_diagnostics(self) -> None:
        now = time.monotonic()
        dt = max(now - self._diag_t, 1e-9)
        rate = self._diag_frames / dt
        self._diag_frames, self._diag_t = 0, now
        level, message = self.status()
        drops, self._diag_drops = self._diag_drops, 0
        ds = self.decoder.stats
        if drops:  # values out of the advisor's ranges: dropped, said by name
            level = max(level, WARN)
            message += f"; {drops} sample(s) dropped out of range, last: {ds.last_dropped}"
        with self._lock:
            ps = self.parser.stats
            stats = {"frames": ps.frames, "items": ps.items, "garbled": ps.garbled,
                     "unknown_items": ps.unknown_items, "null_items": ps.null_items,
                     "stray_lines": ps.stray_lines, "oversized_lines": ps.oversized_lines,
                     "bad_times": ps.bad_times, "bytes": ps.bytes}
            unknown_codes = ",".join(sorted(ps.unknown_codes))
        values = {"connected": str(self.connected).lower(), "source": self.cfg.source,
                  "frames_per_s": f"{rate:.2f}",
                  "last_frame_age_s": ("never" if self._last_frame is None
                                       else f"{now - self._last_frame:.2f}"),
                  **{k: str(n) for k, n in stats.items()}, "unknown_codes": unknown_codes,
                  "published.wob": str(ds.wob), "published.steering": str(ds.steering),
                  "published.survey": str(ds.survey), "survey_repeats": str(ds.survey_repeats),
                  **{f"missing.{k}": str(n) for k, n in sorted(ds.missing.items())},
                  **{f"dropped.{k}": str(ds.dropped.get(k, 0)) for k in DROP_KINDS},
                  "last_dropped": ds.last_dropped,
                  "reconnects": str(self.reconnects), "publish_errors": str(self.publish_errors),
                  **self._pubs.flow_values()}
        self._pubs.diagnostics(level, DIAGNOSTIC_NAME, NODE_NAME, message, values)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``bha_advisor_wits_bridge`` console script (exit 2 on bad settings)."""
    return run_bridge(lambda: WitsBridge(argv=sys.argv if args is None else args), NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
