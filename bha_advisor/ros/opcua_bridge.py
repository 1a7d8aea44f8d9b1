"""The ``bha_advisor_opcua_bridge`` node: a rig's OPC UA variables in, the advisor's inputs out.

It connects to the rig's OPC UA server (``opcua.url``, loopback by default; security None or
Basic256Sha256 with certificate files), creates one subscription with a monitored item per
mapped variable (:mod:`bha_advisor.rig.opcua_map`: node id, unit, scale; data-change trigger
status-value-timestamp, a queue per item, so every value the rig writes is reported, not
polled) and makes the advisor's samples of the values (:class:`~bha_advisor.rig.opcua_map.Assembler`),
stamped with their source timestamps, in SI units. It publishes them on ``wob``,
``rss_command`` and ``survey`` through the same publishers as the WITS bridge
(:class:`~bha_advisor.ros.rig_source.SamplePublishers`).

A lost connection (a server restart, a dead link) is retried with exponential backoff; a
mapped node the server lacks is reported and its samples go out without it (asked for again
at the next connection). ``/diagnostics`` says, at 1 Hz, whether the link is up, the values
and samples counted, the values refused by field (wrong type, NaN, a bad status) and the
missing nodes; a lost link is WARN, and ERROR once it has been down for
``opcua.error_after_s``. Nothing the server sends stops the node.
Its DDS sockets are on 127.0.0.1 unless ``BHA_ADVISOR_DDS=network``, as the advisor node's.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from asyncua import Client, ua
from asyncua.common.subscription import DataChangeEvent, StatusChangeEvent
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
from rclpy.context import Context
from rclpy.parameter import Parameter

from bha_advisor.params.table import ParameterError
from bha_advisor.rig.opcua_map import DEFAULT_MAP_FILE, NS_PER_US, Assembler, NodeRef, load_map
from bha_advisor.rig.wits_map import Sample
from bha_advisor.ros.rig_source import (
    OK,
    SAMPLE_PARAMS,
    WARN,
    BridgeParam,
    RigBridge,
    run_bridge,
)

NODE_NAME = "bha_advisor_opcua_bridge"
DIAGNOSTIC_NAME = "bha_advisor: opcua bridge"
DEFAULT_URL = "opc.tcp://127.0.0.1:4840/bha_advisor/rig"
SECURITY = ("None", "Basic256Sha256")
EVENT_WAIT_S = 0.1  # s: the longest wait for a notification, so stop and hold are seen
DRAIN_WAIT_S = 0.001  # s: events already queued come at once; this ends a batch
MAX_BATCH = 100000  # events of one batch at most
DISCONNECT_TIMEOUT_S = 2.0  # s
STOP_MARGIN_S = 3.0  # s beyond the disconnect the client thread gets to end at stop
EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
EVERY_WRITE = ua.DataChangeTrigger.StatusValueTimestamp  # a new source timestamp is a change too
FIRST_HANDLE = 1  # client handles of the monitored items: FIRST_HANDLE + index in the mapping


BRIDGE_PARAMS: tuple[BridgeParam, ...] = (
    BridgeParam("opcua.url", DEFAULT_URL, "the rig's OPC UA server endpoint, opc.tcp://HOST:PORT/PATH"),
    BridgeParam("opcua.map_file", "", "OPC UA node mapping YAML (empty: the shipped default)"),
    BridgeParam("opcua.security", "None", "security policy: None or Basic256Sha256 (sign and encrypt)"),
    BridgeParam("opcua.certificate", "", "client certificate file, .der or .pem (Basic256Sha256)"),
    BridgeParam("opcua.private_key", "", "client private key file, .pem or .der (Basic256Sha256)"),
    BridgeParam("opcua.server_certificate", "",
                "server certificate file (Basic256Sha256; empty: the one the endpoint offers)"),
    BridgeParam("opcua.publishing_interval_ms", 50.0, "subscription publishing interval [ms]", 1.0, 60000.0),
    BridgeParam("opcua.queue_size", 10000, "queue of each monitored item on the server [values]", 1, 100000),
    BridgeParam("opcua.hold_s", 1.0, "longest wait of a main value for its companions [s]", 0.0, 60.0),
    BridgeParam("opcua.connect_timeout_s", 5.0, "connect and request timeout [s]", 0.1, 600.0),
    BridgeParam("opcua.watchdog_s", 5.0, "server probe period and reply timeout (no reply: link lost) [s]",
                0.1, 600.0),
    BridgeParam("opcua.reconnect_min_s", 0.5, "first reconnect delay; doubles per failure [s]", 0.01, 600.0),
    BridgeParam("opcua.reconnect_max_s", 30.0, "longest reconnect delay [s]", 0.01, 3600.0),
    BridgeParam("opcua.error_after_s", 30.0, "link down this long: ERROR (before: WARN) [s]", 0.0, 86400.0),
    BridgeParam("opcua.stale_after_s", 10.0, "no value this long while connected: WARN [s]", 0.01, 86400.0),
    *SAMPLE_PARAMS,
)


OPCUA_PREFIX = "opcua."


@dataclass(frozen=True)
class OpcuaConfig:
    """The bridge's settings, read once from its parameters."""

    url: str
    map_file: Path
    security: str
    certificate: str
    private_key: str
    server_certificate: str
    publishing_interval_ms: float
    queue_size: int
    hold_s: float
    connect_timeout_s: float
    watchdog_s: float
    reconnect_min_s: float
    reconnect_max_s: float
    error_after_s: float
    stale_after_s: float
    force_max_n: float


def stamp_of(dt: datetime) -> int:
    """An OPC UA timestamp (a datetime, UTC when naive) as ns since 1970."""
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    return ((dt - EPOCH) // timedelta(microseconds=1)) * NS_PER_US


class LinkLostError(Exception):
    """The server is gone (a status change, a lost transport)."""


class OpcuaBridge(RigBridge):
    """The bridge node. Raises ParameterError/ConfigError at construction for bad settings."""

    def __init__(self, *, context: Context | None = None, cli_args: list[str] | None = None,
                 parameter_overrides: list[Parameter] | None = None,
                 argv: Sequence[str] | None = None) -> None:
        """``argv``: the process arguments rclpy was initialised with (default ``sys.argv``),
        searched with ``cli_args`` for params files and ``-p`` names to check."""
        super().__init__(NODE_NAME, BRIDGE_PARAMS, OPCUA_PREFIX, context=context, cli_args=cli_args,
                         parameter_overrides=parameter_overrides, argv=argv,
                         lossless=False)  # the server samples its variables: nothing to hold back
        self.cfg = self._read_config()
        self.map = load_map(self.cfg.map_file)
        self.assembler = Assembler(self.map, self.cfg.force_max_n, self.cfg.hold_s)
        self._fields = list(self.map.channels)
        self.sessions = 0
        self.missing: dict[str, str] = {}  # field -> why its node could not be monitored
        self._last_value: float | None = None
        self._diag_values = 0
        self._diag_t = time.monotonic()
        self._refused_seen = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self.start_worker(self._thread_main, "opcua-client", DISCONNECT_TIMEOUT_S + STOP_MARGIN_S)
        self.get_logger().info(f"subscribing to {self.cfg.url} (security {self.cfg.security}), "  # type: ignore[no-untyped-call]
                               f"mapping {self.map.source}")

    def _read_config(self) -> OpcuaConfig:
        def v(name: str) -> Any:
            return self.get_parameter(name).value

        url = str(v("opcua.url"))
        parts = urlparse(url)
        if parts.scheme != "opc.tcp" or not parts.hostname:
            raise ParameterError("opcua.url", url, "must be opc.tcp://HOST:PORT/PATH")
        security = str(v("opcua.security"))
        if security not in SECURITY:
            raise ParameterError("opcua.security", security, "must be one of " + ", ".join(SECURITY))
        cert, key = str(v("opcua.certificate")), str(v("opcua.private_key"))
        server_cert = str(v("opcua.server_certificate"))
        if security != "None":
            for name, path in (("opcua.certificate", cert), ("opcua.private_key", key),
                               ("opcua.server_certificate", server_cert)):
                if name != "opcua.server_certificate" and not path:
                    raise ParameterError(name, path, f"is needed with opcua.security {security}")
                if path and not Path(path).is_file():
                    raise ParameterError(name, path, "is not a readable file")
        lo, hi = float(v("opcua.reconnect_min_s")), float(v("opcua.reconnect_max_s"))
        if lo > hi:
            raise ParameterError("opcua.reconnect_min_s", lo, f"must not exceed opcua.reconnect_max_s = {hi}")
        map_file = str(v("opcua.map_file")) or str(DEFAULT_MAP_FILE)
        return OpcuaConfig(url, Path(map_file), security, cert, key, server_cert,
                           float(v("opcua.publishing_interval_ms")), int(v("opcua.queue_size")),
                           float(v("opcua.hold_s")), float(v("opcua.connect_timeout_s")),
                           float(v("opcua.watchdog_s")), lo, hi,
                           float(v("opcua.error_after_s")), float(v("opcua.stale_after_s")),
                           float(v("actuator.force_max_n")))

    # -- the client thread -----------------------------------------------------------------------

    def _thread_main(self) -> None:
        logging.getLogger("asyncua").setLevel(logging.CRITICAL)  # its lines: ours say what matters
        try:
            asyncio.run(self._run())
        except Exception as exc:  # never a traceback: note and end the thread
            self.note_error(f"OPC UA client stopped: {exc!r}")

    async def _run(self) -> None:
        self._loop = asyncio.get_running_loop()
        backoff = self.cfg.reconnect_min_s
        while not self._stop.is_set():
            sessions = self.sessions
            try:
                await self._session()
            except (TimeoutError, OSError, ua.UaError, LinkLostError) as exc:
                self.note_error(f"OPC UA link: {type(exc).__name__}: {exc}")
            except Exception as exc:  # never let the client die: note and go on
                self.note_error(f"unexpected error in the OPC UA client: {exc!r}")
            self._set_connected(False)
            self.publish_samples(self._flush(force=True))
            if self._stop.is_set():
                return
            if self.sessions > sessions:  # it had subscribed: start the backoff again
                backoff = self.cfg.reconnect_min_s
            await self._sleep(backoff)
            backoff = min(2.0 * backoff, self.cfg.reconnect_max_s)

    async def _sleep(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while not self._stop.is_set() and time.monotonic() < end:
            await asyncio.sleep(min(EVENT_WAIT_S, end - time.monotonic()))

    async def _session(self) -> None:
        """One connection: subscribe, pump notifications until the link is lost or stop."""
        c = self.cfg
        client = Client(c.url, timeout=c.connect_timeout_s, watchdog_intervall=c.watchdog_s)
        lost = asyncio.Event()

        async def on_lost(_exc: Exception) -> None:
            lost.set()

        client.connection_lost_callback = on_lost
        if c.security == "Basic256Sha256":
            await client.set_security(SecurityPolicyBasic256Sha256, c.certificate, c.private_key,
                                      server_certificate=c.server_certificate or None,
                                      mode=ua.MessageSecurityMode.SignAndEncrypt)
        await asyncio.wait_for(client.connect(), c.connect_timeout_s)
        try:
            sub = await client.create_subscription(c.publishing_interval_ms, None,
                                                   queue_maxsize=max(1000, 10 * c.queue_size))
            handles = await self._monitor(client, sub)
            self.sessions += 1
            self.reconnects = self.sessions - 1  # subscribed again after a lost link
            self._set_connected(True)
            self.get_logger().info(  # type: ignore[no-untyped-call]
                f"subscribed to {len(handles)} of {len(self._fields)} variables at {c.url}"
                + (f"; missing: {', '.join(f'{k} ({v})' for k, v in self.missing.items())}"
                   if self.missing else ""))
            while not self._stop.is_set():
                if lost.is_set():
                    raise LinkLostError("the server connection was lost")
                batch = await self._next_batch(sub)
                samples: list[Sample] = []
                for ev in batch:
                    if isinstance(ev, DataChangeEvent):
                        samples += self._on_value(handles, ev)
                samples += self._flush()
                self.publish_samples(sorted(samples, key=lambda s: s.stamp_ns))
                for ev in batch:
                    if isinstance(ev, StatusChangeEvent) and not ev.notification.Status.is_good():
                        raise LinkLostError(f"subscription status {ev.notification.Status.name}")
        finally:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(client.disconnect(), DISCONNECT_TIMEOUT_S)

    async def _next_batch(self, sub: Any) -> list[Any]:
        """The events of one publish response (those queued together), after waiting for one.

        A response lists the values by monitored item; its samples are published in stamp
        order, so the node sees them interleaved as the rig wrote them."""
        batch: list[Any] = []
        ev = await sub.next_event(timeout=EVENT_WAIT_S)
        while ev is not None and len(batch) < MAX_BATCH:
            batch.append(ev)
            ev = await sub.next_event(timeout=DRAIN_WAIT_S) if len(batch) < MAX_BATCH else None
        if ev is not None:
            batch.append(ev)
        return batch

    async def _nodeid(self, client: Client, ref: NodeRef) -> ua.NodeId:
        if ref.namespace_uri is None:
            return ua.NodeId.from_string(ref.text)
        index = await client.get_namespace_index(ref.namespace_uri)  # raises if the server lacks it
        node = ua.NodeId.from_string(f"ns={index};{ref.kind}={ref.identifier}")
        return ua.NodeId(node.Identifier, index, node.NodeIdType)

    async def _monitor(self, client: Client, sub: Any) -> dict[int, str]:
        """Create the monitored items; returns client handle -> field of those the server made."""
        requests, fields, missing = [], [], {}
        for k, name in enumerate(self._fields):
            try:
                nodeid = await self._nodeid(client, self.map.channels[name].node)
            except (ValueError, ua.UaError) as exc:
                missing[name] = f"namespace not on the server: {exc}"
                continue
            params = ua.MonitoringParameters(
                ClientHandle=FIRST_HANDLE + k, SamplingInterval=0.0, QueueSize=self.cfg.queue_size,
                DiscardOldest=True, Filter=ua.DataChangeFilter(Trigger=EVERY_WRITE))
            requests.append(ua.MonitoredItemCreateRequest(
                ItemToMonitor=ua.ReadValueId(NodeId=nodeid, AttributeId=ua.AttributeIds.Value),
                MonitoringMode=ua.MonitoringMode.Reporting, RequestedParameters=params))
            fields.append(name)
        results = await sub.create_monitored_items(requests) if requests else []
        handles = {}
        for name, req, res in zip(fields, requests, results, strict=True):
            if isinstance(res, ua.StatusCode):
                missing[name] = f"{self.map.channels[name].node.text}: {res.name}"
            else:
                handles[req.RequestedParameters.ClientHandle] = name
        with self._lock:
            self.missing = missing
            self.assembler.set_absent(frozenset(missing))
        return handles

    def _on_value(self, handles: dict[int, str], ev: DataChangeEvent) -> list[Sample]:
        name = handles.get(ev.data.subscription_data.client_handle)
        if name is None:
            return []
        dv = ev.data.monitored_item.Value
        self._last_value = time.monotonic()
        self._diag_values += 1
        status = dv.StatusCode if dv is not None and dv.StatusCode is not None else ua.StatusCode()
        when = dv.SourceTimestamp if dv is not None else None
        if when is None:  # no source time: an initial or status-only value, not a measurement
            if not status.is_good() or ev.value is None:
                with self._lock:
                    self.assembler.refuse(name, f"status {status.name}, no source timestamp")
                return []
            when = dv.ServerTimestamp or datetime.now(UTC)
        with self._lock:
            return self.assembler.feed(name, ev.value, stamp_of(when), time.monotonic(),
                                       good=status.is_good(), status=status.name)

    def _flush(self, force: bool = False) -> list[Sample]:
        with self._lock:
            return self.assembler.flush_due(float("inf") if force else time.monotonic())

    def _set_connected(self, up: bool) -> None:
        if up != self.connected or not up:
            self.connected = up
            self._down_since = None if up else (self._down_since or time.monotonic())
        self.publish_diagnostics()

    # -- diagnostics ----------------------------------------------------------------------------

    def status(self) -> tuple[int, str]:
        """(level, message) of the link now."""
        now = time.monotonic()
        if not self.connected:
            return self.link_down_status("OPC UA", self.cfg.error_after_s)
        with self._lock:
            missing = dict(self.missing)
            refused = sum(self.assembler.stats.refused.values())
            last_refusal = self.assembler.stats.last_refusal
        if missing:
            return WARN, "connected; missing nodes: " + ", ".join(f"{k} ({v})" for k, v in missing.items())
        if self._last_value is None or now - self._last_value > self.cfg.stale_after_s:
            return WARN, "connected, no OPC UA value for " + (
                "ever" if self._last_value is None else f"{now - self._last_value:.1f} s")
        if refused > self._refused_seen:
            self._refused_seen = refused
            return WARN, f"connected; values refused, latest {last_refusal}"
        return OK, "connected, OPC UA values arriving"

    def publish_diagnostics(self) -> None:
        now = time.monotonic()
        rate = self._diag_values / max(now - self._diag_t, 1e-9)
        self._diag_values, self._diag_t = 0, now
        level, message = self.status()
        with self._lock:
            st = self.assembler.stats
            values = {"connected": str(self.connected).lower(), "url": self.cfg.url,
                      "security": self.cfg.security, "values_per_s": f"{rate:.2f}",
                      "last_value_age_s": ("never" if self._last_value is None
                                           else f"{now - self._last_value:.2f}"),
                      "values": str(st.values),
                      **{f"published.{g}": str(n) for g, n in st.published.items()},
                      **{f"refused.{k}": str(n) for k, n in sorted(st.refused.items())},
                      "last_refusal": st.last_refusal, "repeats": str(st.repeats),
                      "incomplete_surveys": str(st.incomplete_surveys),
                      "survey_repeats": str(st.survey_repeats), "overflow": str(st.overflow),
                      **{f"missing.{k}": v for k, v in sorted(self.missing.items())},
                      "sessions": str(self.sessions), "reconnects": str(self.reconnects),
                      "publish_errors": str(self._pubs.errors), **self._pubs.flow_values()}
        self._pubs.diagnostics(level, DIAGNOSTIC_NAME, NODE_NAME, message, values)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``bha_advisor_opcua_bridge`` console script (exit 2 on bad settings)."""
    return run_bridge(lambda: OpcuaBridge(argv=sys.argv if args is None else args), NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
