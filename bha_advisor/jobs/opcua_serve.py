"""The ``bha-advisor opcua-serve`` job: an OPC UA rig simulator (asyncua server, no ROS).

The server holds one Double variable per mapped field under the mapping's node ids (each
namespace of the mapping registered, by URI or up to its index) and writes a bag's inputs to
them on the bag's timing scaled by ``rate`` (:mod:`bha_advisor.rig.opcua_sim`), each value
with the sample's stamp as source timestamp. It starts, and after each restart fault goes
on, only when a client monitors every variable it serves (told by the server's
``ItemSubscriptionCreated`` callback), so a subscriber that comes in time loses nothing; it
stops ``linger_s`` after the last write, so the last notifications are published.
It binds 127.0.0.1 unless told otherwise; ``--certificate`` and ``--private-key`` make it
offer Basic256Sha256 (sign and encrypt) only.
"""

from __future__ import annotations

import asyncio
import logging
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from asyncua import Server, ua
from asyncua.common.callback import CallbackType, ServerItemCallback

from bha_advisor.bag.bags import BagReadReport
from bha_advisor.params.table import SPECS
from bha_advisor.rig.opcua_map import DEFAULT_MAP_FILE, NS_PER_US, NodeRef, OpcuaMap, load_map
from bha_advisor.rig.opcua_sim import Faults, OpcuaServeError, Write, build_writes
from bha_advisor.rig.wits_sim import is_loopback, samples_from_bag

EPOCH = datetime(1970, 1, 1, tzinfo=UTC)
SEND_SLICE_S = 0.05  # s: the longest sleep between writes, so a stop request is seen
LINGER_S = 2.0  # s served after the last write, for the last publish responses
PLACEHOLDER_NS = "urn:bha-advisor:opcua-serve:namespace-{}"  # fills the indexes below a mapped one
BAD_STATUS = ua.StatusCodes.BadSensorFailure
INITIAL_STATUS = ua.StatusCodes.BadWaitingForInitialData
DEFAULT_URL = "opc.tcp://127.0.0.1:4840/bha_advisor/rig"


def stamp_datetime(stamp_ns: int) -> datetime:
    """A stamp (ns since 1970, UTC) as the datetime of an OPC UA source timestamp (us)."""
    return EPOCH + timedelta(microseconds=stamp_ns // NS_PER_US)


@dataclass
class ServeReport:
    writes: int = 0
    samples: int = 0
    restarts: int = 0
    clients: int = 0  # times every served variable was found monitored


class RigServer:
    """The simulator's OPC UA server of one mapping (one of them at a time, restartable).

    Its variables are of data type Number (any numeric type), so a wrong-type value can be
    written once the value was cleared by a bad status.

    Raises:
        OpcuaServeError: a bad URL, certificate or key, or the address cannot be bound.
    """

    def __init__(self, opcua_map: OpcuaMap, url: str, absent: frozenset[str] = frozenset(),
                 certificate: str = "", private_key: str = "",
                 log: Callable[[str], None] = print) -> None:
        parts = urlparse(url)
        if parts.scheme != "opc.tcp" or not parts.hostname:
            raise OpcuaServeError(f"--url {url}: must be opc.tcp://HOST:PORT/PATH")
        if bool(certificate) != bool(private_key):
            raise OpcuaServeError("--certificate and --private-key go together")
        self.map = opcua_map
        self.url = url
        self.absent = absent
        self.certificate = certificate
        self.private_key = private_key
        self.log = log
        self.server: Server | None = None
        self.nodes: dict[str, ua.NodeId] = {}
        self.monitored: set[ua.NodeId] = set()
        self.ready = asyncio.Event()

    @property
    def served(self) -> list[str]:
        return [f for f in self.map.channels if f not in self.absent]

    async def start(self) -> None:
        server = Server()
        await server.init()
        server.set_endpoint(self.url)
        server.set_server_name("bha_advisor opcua-serve rig simulator")
        if self.certificate:
            try:
                await server.load_certificate(self.certificate)
                await server.load_private_key(self.private_key)
            except (OSError, ValueError) as exc:
                raise OpcuaServeError(f"cannot load the certificate or key: {exc}") from None
            server.set_security_policy([ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt])
        else:
            server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
        rig = await server.nodes.objects.add_object(ua.NodeId("bha_advisor.simulator", 1), "Rig")
        self.nodes = {}
        for name in self.served:
            nodeid = await self._nodeid(server, self.map.channels[name].node)
            var = await rig.add_variable(nodeid, name, ua.Variant(float("nan"), ua.VariantType.Double),
                                         datatype=ua.NodeId(ua.ObjectIds.Number))
            await var.write_value(ua.DataValue(StatusCode=ua.StatusCode(INITIAL_STATUS)))
            self.nodes[name] = nodeid
        self.monitored = set()
        self.ready = asyncio.Event()
        server.subscribe_server_callback(CallbackType.ItemSubscriptionCreated, self._on_items)
        try:
            await server.start()
        except OSError as exc:
            raise OpcuaServeError(f"cannot listen on {self.url}: {exc.strerror or exc}") from None
        self.server = server

    async def _nodeid(self, server: Server, ref: NodeRef) -> ua.NodeId:
        if ref.namespace_uri is not None:
            index = await server.register_namespace(ref.namespace_uri)
        else:
            index = int(ref.namespace_index or 0)
            while (have := len(await server.get_namespace_array())) <= index:
                await server.register_namespace(PLACEHOLDER_NS.format(have))
        node = ua.NodeId.from_string(f"ns={index};{ref.kind}={ref.identifier}")
        return ua.NodeId(node.Identifier, index, node.NodeIdType)

    def _on_items(self, event: ServerItemCallback, _dispatcher: Any) -> None:
        for req, res in zip(event.request_params.ItemsToCreate, event.response_params, strict=False):
            if res.StatusCode.is_good():
                self.monitored.add(req.ItemToMonitor.NodeId)
        if all(n in self.monitored for n in self.nodes.values()):
            self.ready.set()

    async def write(self, w: Write) -> None:
        if self.server is None:
            return
        variant = (ua.Variant(w.value, ua.VariantType.String) if isinstance(w.value, str)
                   else ua.Variant(float(w.value), ua.VariantType.Double))
        status = ua.StatusCode(ua.StatusCodes.Good if w.good else BAD_STATUS)
        value = ua.DataValue(variant, StatusCode=status, SourceTimestamp=stamp_datetime(w.stamp_ns),
                             ServerTimestamp=datetime.now(UTC))
        # the address space's write returns its status (the server's wrapper drops it)
        result = await self.server.iserver.aspace.write_attribute_value(self.nodes[w.field],
                                                                        ua.AttributeIds.Value, value)
        if not result.is_good():
            raise OpcuaServeError(f"the server refused write {w}: {result.name}")

    async def stop(self) -> None:
        if self.server is not None:
            server, self.server = self.server, None
            await server.stop()


async def serve(writes: list[Write], rig: RigServer, rate: float, faults: Faults,
                should_stop: Callable[[], bool], log: Callable[[str], None],
                linger_s: float = LINGER_S, announce: Callable[[], None] = lambda: None) -> ServeReport:
    """Serve every write on its timing, restarting the server as the faults say; ``announce``
    is called once the server listens."""
    report = ServeReport()
    await rig.start()
    announce()
    try:
        idx = 0
        while idx < len(writes) and not should_stop():
            while not rig.ready.is_set() and not should_stop():
                await asyncio.sleep(SEND_SLICE_S)
            if should_stop():
                break
            report.clients += 1
            log(f"every variable monitored; from write {idx + 1} of {len(writes)}")
            start, base = time.monotonic(), writes[idx].due_s
            while idx < len(writes) and not should_stop():
                w = writes[idx]
                delay = start + (w.due_s - base) / rate - time.monotonic()
                while delay > 0 and not should_stop():
                    await asyncio.sleep(min(delay, SEND_SLICE_S))
                    delay = start + (w.due_s - base) / rate - time.monotonic()
                await rig.write(w)
                report.writes += 1
                idx += 1
                last_of_sample = idx == len(writes) or writes[idx].sample != w.sample
                if last_of_sample:
                    report.samples += 1
                if last_of_sample and faults.restart_every and report.samples % faults.restart_every == 0 \
                        and idx < len(writes):
                    await asyncio.sleep(linger_s / 4)  # the writes so far reach the client first
                    log(f"fault: restarting the server after sample {w.sample}")
                    await rig.stop()
                    await rig.start()
                    report.restarts += 1
                    break
        end = time.monotonic() + linger_s
        while time.monotonic() < end and not should_stop():
            await asyncio.sleep(SEND_SLICE_S)
    finally:
        await rig.stop()
    return report


def run_opcua_serve(bag: str | Path, *, url: str = DEFAULT_URL, rate: float = 1.0,
                    map_file: str | Path | None = None, params: dict[str, Any] | None = None,
                    nan_every: int = 0, bad_type_every: int = 0, bad_status_every: int = 0,
                    restart_every: int = 0, remove_node: str = "", seed: int = 1,
                    certificate: str = "", private_key: str = "") -> int:
    """Serve ``bag``; prints ``listening on URL`` first (flushed) and a summary at the end.

    Raises:
        OpcuaServeError, ServeError (of the bag), BagError, ConfigError: bad bag, mapping, options or address.
    """
    if not rate > 0.0:
        raise OpcuaServeError(f"--rate {rate}: must be > 0")
    force_max_n = float((params or {}).get("actuator.force_max_n", SPECS["actuator.force_max_n"].default))
    opcua_map = load_map(map_file or DEFAULT_MAP_FILE)
    faults = Faults(nan_every, bad_type_every, bad_status_every, restart_every, remove_node, seed)
    report = BagReadReport(str(bag))
    writes = build_writes(samples_from_bag(bag, report), opcua_map, force_max_n, faults)
    if report.damage is not None:
        print(f"bha-advisor opcua-serve: warning: {report.damage}; serving the inputs read", file=sys.stderr)
    host = urlparse(url).hostname or ""
    if not is_loopback(host):
        print(f"bha-advisor opcua-serve: warning: listening on {host}, not loopback: anyone who can reach "
              "this address can read the rig's variables", file=sys.stderr)
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)  # its own lines: ours say what matters

    def log(text: str) -> None:
        print(f"opcua-serve: {text}", file=sys.stderr, flush=True)

    stop = asyncio.Event()

    async def main() -> ServeReport:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        rig = RigServer(opcua_map, url, frozenset({remove_node} - {""}), certificate, private_key, log)
        return await serve(writes, rig, rate, faults, stop.is_set, log, announce=lambda: print(
            f"opcua-serve: listening on {url}, {len(writes)} writes at {rate:g}x", flush=True))

    rep = asyncio.run(main())
    print(f"opcua-serve: wrote {rep.writes} of {len(writes)} values ({rep.samples} samples), "
          f"{rep.restarts} restart(s) on purpose", flush=True)
    return 0 if rep.writes == len(writes) else 1
