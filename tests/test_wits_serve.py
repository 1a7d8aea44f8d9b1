"""The WITS0 rig simulator: its bytes, its faults on a real socket, and its command-line errors."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bha_advisor.cli import main
from bha_advisor.rig.wits import WitsFrame, WitsItem, WitsParser, parse_all, serialize
from bha_advisor.rig.wits_map import Sample, load_map
from bha_advisor.rig.wits_sim import (
    REFUSAL,
    UNKNOWN_CODE,
    Faults,
    ServeError,
    ServeReport,
    Unit,
    WitsServer,
    build_units,
    decode_units,
    samples_from_bag,
)

REPO = Path(__file__).resolve().parents[1]
BAG = REPO / "bags" / "synthetic.mcap"
CLI = Path(sys.executable).with_name("bha-advisor")
FORCE_MAX_N = 7500.0


@pytest.fixture(scope="module")
def samples() -> list[Sample]:
    return samples_from_bag(BAG)


def test_one_frame_per_input_in_the_default_codes(samples: list[Sample]) -> None:
    m = load_map()
    units = build_units(samples, m, FORCE_MAX_N)
    assert len(units) == len(samples) == 7127
    frames = parse_all(b"".join(u.data for u in units), known=m.known)
    assert len(frames) == len(samples) and all(f.time_from_wits for f in frames)
    records: dict[str, set[str]] = {}
    for s, f in zip(samples, frames, strict=True):
        records.setdefault(type(s).__name__, set()).update(it.code[:2] for it in f.items)
    assert records == {"WobSample": {"01"}, "SteeringSample": {"80"}, "SurveySample": {"07"}}
    assert all(abs(f.stamp_ns - s.stamp_ns) <= 500 for s, f in zip(samples, frames, strict=True))
    decoded = decode_units(units, m, FORCE_MAX_N)
    assert [type(s) for s in decoded] == [type(s) for s in samples]  # every survey depth is new


def test_faults_are_deterministic_and_as_asked(samples: list[Sample]) -> None:
    m = load_map()
    f = Faults(garbage_every=7, null_every=13, seed=3)
    units = build_units(samples[:700], m, FORCE_MAX_N, f)
    assert [u.data for u in units] == [u.data for u in build_units(samples[:700], m, FORCE_MAX_N, f)]
    assert sum(1 for u in units if u.frame_start > 0) == 700 // 7  # garbage before the frame
    p = WitsParser(m.known)
    frames = [e for u in units for e in p.feed(u.data) if isinstance(e, WitsFrame)]
    assert len(frames) == 700 and p.stats.garbled == 0
    assert p.stats.unknown_items == 700 // 7 and p.stats.unknown_codes == {UNKNOWN_CODE}
    assert p.stats.stray_lines == 700 // 7
    clean = WitsParser(m.known)
    for u in build_units(samples[:700], m, FORCE_MAX_N):
        clean.feed(u.data)
    assert p.stats.null_items - clean.stats.null_items == 700 // 13  # (the toolface is null throughout)
    assert all(f.time_from_wits for f in frames)  # the time is never nulled


CLIENT_WAIT_S = 60.0  # s at most for the client to read every connection to its end


def _client(port: int, connections: list[bytes], stop: threading.Event) -> None:
    """A raw TCP client that reconnects until the server is gone, keeping each connection's bytes."""
    while not stop.is_set():
        try:
            s = socket.create_connection(("127.0.0.1", port), timeout=1.0)
        except OSError:
            time.sleep(0.05)
            continue
        got = b""
        with s:
            while True:
                try:
                    data = s.recv(65536)
                except TimeoutError:
                    continue
                except OSError:  # reset: queued on the listening socket as the server closed it
                    break
                if not data:
                    break
                got += data
        connections.append(got)


def test_dropped_connections_resend_the_cut_frame_whole(samples: list[Sample]) -> None:
    m = load_map()
    faults = Faults(split=True, drop_every=40, garbage_every=9, seed=2)
    units = build_units(samples[:200], m, FORCE_MAX_N, faults)
    server = WitsServer(units, rate=1e6, faults=faults, log=lambda _: None)
    conns: list[bytes] = []
    stop = threading.Event()
    th = threading.Thread(target=_client, args=(server.address[1], conns, stop), daemon=True)
    th.start()
    rep = server.serve()
    end = time.monotonic() + CLIENT_WAIT_S
    while len(conns) < rep.connections and time.monotonic() < end:  # the client read each to its end
        time.sleep(0.01)
    stop.set()
    th.join(5)
    # a drop every 40 frames sent on one connection; the last connection ends cleanly
    assert rep.frames_sent == 200 and rep.drops == (200 - 1) // 40 and rep.connections == rep.drops + 1
    frames = []
    cut = 0
    for data in conns:  # a fresh parser per connection, as the bridge does
        p = WitsParser(m.known)
        frames += [e for e in p.feed(data) if isinstance(e, WitsFrame)]
        cut += len(p.reset())  # the half frame before each drop
    assert cut == rep.drops
    whole = b"".join(u.data for u in units)
    expected = [e for e in WitsParser(m.known).feed(whole) if isinstance(e, WitsFrame)]
    assert frames == expected


def test_a_port_in_use_is_a_clear_error() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        with pytest.raises(ServeError, match=r"cannot listen on 127\.0\.0\.1"):
            WitsServer([], port=busy.getsockname()[1])


@pytest.mark.parametrize("args,words", [
    (["/nonexistent.mcap"], "cannot be opened"),
    (["JUNK"], "not an MCAP file"),
    ([str(BAG), "--map", "JUNK"], "not UTF-8"),
    ([str(BAG), "--port", "70000"], "--port 70000"),
    ([str(BAG), "--rate", "0"], "--rate 0.0: must be > 0"),
    ([str(BAG), "--drop-every", "-1"], "--drop-every -1"),
])
def test_bad_command_lines_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                args: list[str], words: str) -> None:
    junk = tmp_path / "junk.bin"
    junk.write_bytes(bytes(range(256)) * 8)
    code = main(["wits-serve", *(str(junk) if a == "JUNK" else a for a in args)])
    err = capsys.readouterr().err
    assert code == 2 and words in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1


def test_serve_prints_its_port_and_serves_a_client_end_to_end(tmp_path: Path) -> None:
    proc = subprocess.Popen([str(CLI), "wits-serve", str(BAG), "--port", "0", "--rate", "1e9"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("wits-serve: listening on 127.0.0.1:"), line
        port = int(line.split(":")[2].split(",")[0])
        with socket.create_connection(("127.0.0.1", port), timeout=10.0) as s:
            data = b""
            while chunk := s.recv(65536):
                data += chunk
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "sent 7127 of 7127 frames" in out
    assert len(parse_all(data)) == 7127


# -- several clients: own queues, slow ones cut off, a cap with a named refusal ---------------------

def _units(n: int, spacing_s: float = 0.0) -> list[Unit]:
    return [Unit(k * spacing_s, serialize([WitsItem("0108", 1000.0 + k), WitsItem("0116", float(k % 997))]),
                 0) for k in range(n)]


class _Running:
    """A WitsServer serving in a thread, its log kept; stopped and joined (bounded) at the end."""

    def __init__(self, server: WitsServer, lines: list[str]) -> None:
        self.server = server
        self.lines = lines
        self.stop = threading.Event()
        self.report: ServeReport | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        self.report = self.server.serve(self.stop.is_set)

    def wait(self, cond: Callable[[], bool], timeout_s: float = 30.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if cond():
                return True
            time.sleep(0.01)
        return cond()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(30.0)
        assert not self.thread.is_alive()


def _read_all(sock: socket.socket, timeout_s: float = 60.0) -> bytes:
    sock.settimeout(timeout_s)
    data = b""
    while chunk := sock.recv(65536):
        data += chunk
    return data


def test_a_client_that_never_reads_does_not_starve_another() -> None:
    units = _units(20_000)  # about 1 MB: more than a non-reader's buffers and queue hold
    lines: list[str] = []
    server = WitsServer(units, rate=1.0, queue_bytes=128 * 1024, log=lines.append)
    run = _Running(server, lines)
    port = server.address[1]
    idle = socket.socket()
    idle.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    try:
        idle.connect(("127.0.0.1", port))  # connects first and never reads
        assert run.wait(lambda: server.clients == 1)
        with socket.create_connection(("127.0.0.1", port), timeout=30.0) as reader:
            data = _read_all(reader)
        assert run.wait(lambda: run.report is not None, 60.0)
    finally:
        idle.close()
        run.close()
    frames = parse_all(data)
    assert frames, "the second client received nothing"
    expected = parse_all(b"".join(u.data for u in units))
    assert frames == expected[len(expected) - len(frames):]  # from where it joined to the end, whole
    assert run.report is not None and run.report.frames_sent == len(units)
    assert run.report.slow_clients == 1
    assert any("its 131072-byte queue is full" in line and "(not reading): disconnected" in line
               for line in lines), lines


def test_connections_beyond_the_cap_are_refused_by_name_and_idle_ones_cut_off() -> None:
    units = _units(200_000, spacing_s=0.001)  # a long stream: the server is stopped by the test
    lines: list[str] = []
    server = WitsServer(units, rate=1.0, max_clients=3, stall_s=0.5, log=lines.append)
    run = _Running(server, lines)
    port = server.address[1]
    idle: list[socket.socket] = []
    try:
        for _ in range(3):
            s = socket.socket()
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            s.connect(("127.0.0.1", port))
            idle.append(s)
        assert run.wait(lambda: server.clients == 3)
        extra = [socket.create_connection(("127.0.0.1", port), timeout=30.0) for _ in range(20)]
        for s in extra:  # each of the 20 is told why, then closed
            with s:
                assert _read_all(s).decode("ascii") == REFUSAL.format(n=3)
        assert server.report.refused == 20
        # the idle three take no byte while their queues fill: cut off, then a fresh client is served
        assert run.wait(lambda: server.clients == 0 and server.report.slow_clients == 3, 60.0)
        with socket.create_connection(("127.0.0.1", port), timeout=30.0) as fresh:
            fresh.settimeout(30.0)
            got = b""
            while b"!!" not in got:
                chunk = fresh.recv(65536)
                assert chunk, "closed before a frame"
                got += chunk
        assert parse_all(got[:got.rindex(b"!!") + 2])
    finally:
        for s in idle:
            s.close()
        run.close()
    assert sum("took no byte for 0.5 s" in line for line in lines) == 3, lines
    assert sum("refused: 3 clients connected" in line for line in lines) == 20


def test_bad_limits_are_refused() -> None:
    with pytest.raises(ServeError, match="--max-clients 0"):
        WitsServer([], max_clients=0)


@given(st.sampled_from([("wits", "garbage_every"), ("wits", "drop_every"), ("wits", "null_every"),
                        ("opcua", "nan_every"), ("opcua", "bad_type_every"), ("opcua", "bad_status_every"),
                        ("opcua", "restart_every")]), st.integers(-10**6, 10**6))
def test_fault_counts_of_both_rig_simulators(which: tuple[str, str], count: int) -> None:
    """A negative fault count is refused naming the command-line option and the value; 0 and
    above are taken as given."""
    from bha_advisor.rig import opcua_sim, wits_sim

    kind, name = which
    faults, error = ((wits_sim.Faults, wits_sim.ServeError) if kind == "wits"
                     else (opcua_sim.Faults, opcua_sim.OpcuaServeError))
    if count < 0:
        with pytest.raises(error) as err:
            faults(**{name: count})
        assert str(err.value) == f"--{name.replace('_', '-')} {count}: must be >= 0"
    else:
        assert getattr(faults(**{name: count}), name) == count
