"""The ``bha-advisor wits-serve`` job: a bag served as WITS0 over TCP until every frame is sent,
to at most ``--max-clients`` clients at once (each with its own bounded queue)."""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path
from typing import Any

from bha_advisor.bag.bags import BagReadReport
from bha_advisor.params.table import SPECS
from bha_advisor.rig.wits_map import DEFAULT_MAP_FILE, load_map
from bha_advisor.rig.wits_sim import (
    MAX_CLIENTS,
    Faults,
    ServeError,
    WitsServer,
    build_units,
    is_loopback,
    samples_from_bag,
)


def run_wits_serve(bag: str | Path, *, host: str = "127.0.0.1", port: int = 5000, rate: float = 1.0,
                   map_file: str | Path | None = None, params: dict[str, Any] | None = None,
                   split: bool = False, garbage_every: int = 0, drop_every: int = 0, null_every: int = 0,
                   seed: int = 1, max_clients: int = MAX_CLIENTS) -> int:
    """Serve ``bag``; prints ``listening on HOST:PORT`` first (flushed) and a summary at the end.

    Raises:
        ServeError, ConfigError: bad bag, mapping, options or address.
    """
    if not 0 <= port <= 65535:
        raise ServeError(f"--port {port}: must be 0-65535")
    force_max_n = float((params or {}).get("actuator.force_max_n", SPECS["actuator.force_max_n"].default))
    wits_map = load_map(map_file or DEFAULT_MAP_FILE)
    faults = Faults(split=split, garbage_every=garbage_every, drop_every=drop_every, null_every=null_every,
                    seed=seed)
    report = BagReadReport(str(bag))
    units = build_units(samples_from_bag(bag, report), wits_map, force_max_n, faults)
    if report.damage is not None:
        print(f"bha-advisor wits-serve: warning: {report.damage}; serving the {len(units)} inputs read",
              file=sys.stderr)
    if not is_loopback(host):
        print(f"bha-advisor wits-serve: warning: listening on {host}, not loopback: anyone who can reach "
              "this address can read the stream", file=sys.stderr)
    server = WitsServer(units, host, port, rate, faults, max_clients=max_clients,
                        log=lambda text: print(f"wits-serve: {text}", file=sys.stderr, flush=True))
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    h, p = server.address
    print(f"wits-serve: listening on {h}:{p}, {len(units)} frames at {rate:g}x", flush=True)
    rep = server.serve(stop.is_set)
    print(f"wits-serve: sent {rep.frames_sent} of {len(units)} frames over {rep.connections} connection(s), "
          f"{rep.drops} dropped on purpose, {rep.slow_clients} cut off for not reading, "
          f"{rep.refused} refused (over --max-clients {max_clients}), {rep.bytes_received} bytes received",
          flush=True)
    return 0 if rep.frames_sent == len(units) else 1
