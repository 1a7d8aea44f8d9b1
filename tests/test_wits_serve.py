"""The WITS0 rig simulator: its bytes, its faults on a real socket, and its command-line errors."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bha_advisor.cli import main
from bha_advisor.io.wits import WitsFrame, WitsParser, parse_all
from bha_advisor.io.wits_map import Sample, load_map
from bha_advisor.io.wits_serve import (
    UNKNOWN_CODE,
    Faults,
    ServeError,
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
    time.sleep(0.5)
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
