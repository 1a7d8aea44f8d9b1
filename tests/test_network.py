"""Network exposure: every socket of the node, play and record on the loopback address.

Reads the processes' own sockets: the socket inodes of /proc/<pid>/fd matched against
/proc/<pid>/net/{udp,udp6,tcp,tcp6}.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from rosutil import Harness, start_node, stop_node

from bha_advisor.ros.dds import LOOPBACK_PROFILE, PROFILE_VARS

REPO = Path(__file__).resolve().parents[1]
CLI = Path(sys.executable).with_name("bha-advisor")
LOOPBACK_V4 = "0100007F"  # 127.0.0.1 as /proc/net/udp writes it (little-endian hex)
LOOPBACK_V6 = "00000000000000000000000001000000"  # ::1


def _addr(hex_ip: str) -> str:
    """A /proc/net address as text (v4 or v6)."""
    if len(hex_ip) == 8:
        return ".".join(str(int(hex_ip[i:i + 2], 16)) for i in (6, 4, 2, 0))
    words = [hex_ip[i:i + 8] for i in range(0, 32, 8)]
    return ":".join("".join(w[j:j + 2] for j in (6, 4, 2, 0)) for w in words)


def is_loopback(hex_ip: str) -> bool:
    if len(hex_ip) == 8:
        return _addr(hex_ip).startswith("127.")
    return hex_ip == LOOPBACK_V6 or (hex_ip.startswith("0000000000000000FFFF0000") and
                                     _addr(hex_ip[24:]).startswith("127."))


def sockets(pid: int) -> list[tuple[str, str, int]]:
    """(protocol, local address, port) of every inet socket the process holds."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{proto}") as fh:
            next(fh)
            for line in fh:
                f = line.split()
                if f[9] in inodes:
                    ip, port = f[1].split(":")
                    out.append((proto, ip, int(port, 16)))
    return out


@given(a=st.integers(0, 255), b=st.integers(0, 255), c=st.integers(0, 255), d=st.integers(0, 255))
def test_generated_addresses_classify_as_loopback_exactly_for_127(a: int, b: int, c: int, d: int) -> None:
    hex_ip = f"{d:02X}{c:02X}{b:02X}{a:02X}"
    assert _addr(hex_ip) == f"{a}.{b}.{c}.{d}"
    assert is_loopback(hex_ip) == (a == 127)


def _assert_loopback_only(pid: int, what: str) -> list[tuple[str, str, int]]:
    socks = sockets(pid)
    assert socks, f"{what}: no sockets found"
    bad = [(p, _addr(ip), port) for p, ip, port in socks if not is_loopback(ip)]
    assert not bad, f"{what} listens beyond loopback: {bad}"
    return socks


def test_the_shipped_profile_is_what_the_tests_use() -> None:
    assert os.environ[PROFILE_VARS[0]] == str(LOOPBACK_PROFILE) and LOOPBACK_PROFILE.is_file()


def test_node_sockets_are_all_on_loopback() -> None:
    proc = start_node()
    h = Harness("net_harness")
    try:
        h.wait_subscribers(timeout_s=20.0)  # discovery worked over loopback
        h.send_wob(100.0, 150e3)
        h.wait_advisory(lambda a: a.wob_n == 150e3)
        _assert_loopback_only(proc.pid, "bha_advisor_node")
        _assert_loopback_only(os.getpid(), "the test harness")
    finally:
        h.close()
        code, out = stop_node(proc, signal.SIGINT)
    assert code == 0, out


def test_node_without_the_profile_would_listen_on_all_interfaces() -> None:
    """The check can fail: with BHA_ADVISOR_DDS=network (Fast DDS defaults) it sees 0.0.0.0."""
    env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARS}
    env["BHA_ADVISOR_DDS"] = "network"
    proc = subprocess.Popen([str(Path(sys.executable).with_name("bha_advisor_node"))], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20.0
        socks: list[tuple[str, str, int]] = []
        while time.monotonic() < deadline and len(socks) < 3:
            time.sleep(0.2)
            socks = sockets(proc.pid)
        assert any(not is_loopback(ip) for _, ip, _ in socks), socks
    finally:
        stop_node(proc, signal.SIGINT)


def _bridge_sockets(dds: str | None) -> list[tuple[str, str, int]]:
    """The sockets of a bridge started from a shell-like environment: no profile variable set,
    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``BHA_ADVISOR_DDS`` as given; read once it has
    connected to this test's WITS server (on 127.0.0.1) and opened its DDS sockets."""
    env = {k: v for k, v in os.environ.items() if k not in (*PROFILE_VARS, "BHA_ADVISOR_DDS")}
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if dds is not None:
        env["BHA_ADVISOR_DDS"] = dds
    srv = socket.create_server(("127.0.0.1", 0))
    srv.settimeout(20.0)
    proc = subprocess.Popen([str(Path(sys.executable).with_name("bha_advisor_wits_bridge")), "--ros-args",
                             "-p", f"wits.port:={srv.getsockname()[1]}"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        conn, _ = srv.accept()  # the bridge is up and connected
        deadline = time.monotonic() + 20.0
        socks: list[tuple[str, str, int]] = []
        while time.monotonic() < deadline and sum(p.startswith("udp") for p, _, _ in socks) < 3:
            time.sleep(0.2)
            socks = sockets(proc.pid)
        time.sleep(0.5)  # discovery may open more
        socks = sockets(proc.pid)
        conn.close()
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        return socks
    finally:
        stop_node(proc, signal.SIGINT)
        srv.close()


def test_bridge_sockets_are_all_on_loopback_without_a_profile_in_the_environment() -> None:
    """The bridge's own entry point applies the loopback profile, as the node's does."""
    socks = _bridge_sockets(None)
    assert sum(p.startswith("udp") for p, _, _ in socks) >= 3, socks  # its DDS participant
    assert any(p.startswith("tcp") for p, _, _ in socks), socks  # its WITS connection
    bad = [(p, _addr(ip), port) for p, ip, port in socks if not is_loopback(ip)]
    assert not bad, f"bha_advisor_wits_bridge listens beyond loopback: {bad}"


@pytest.mark.slow  # the same opt-out, quick on the node: test_node_without_the_profile_would_listen_...
def test_bridge_with_dds_network_uses_the_fast_dds_defaults() -> None:
    """The check can fail: BHA_ADVISOR_DDS=network opts out, and Fast DDS binds beyond loopback."""
    socks = _bridge_sockets("network")
    assert any(p.startswith("udp") and not is_loopback(ip) for p, ip, _ in socks), socks


@pytest.mark.parametrize("cmd", [["record", "--topics", "nothing_here", "--out", "{tmp}/r.mcap"],
                                 ["play", str(REPO / "bags" / "volve_f9a_8in.mcap"), "--rate", "1e-6",
                                  "--wait-subscribers", "0"]])
def test_play_and_record_sockets_are_on_loopback(tmp_path: Path, cmd: list[str]) -> None:
    proc = subprocess.Popen([str(CLI), *[c.format(tmp=tmp_path) for c in cmd]], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20.0
        socks: list[tuple[str, str, int]] = []
        while time.monotonic() < deadline and len(socks) < 3 and proc.poll() is None:
            time.sleep(0.2)
            socks = sockets(proc.pid)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        _assert_loopback_only(proc.pid, cmd[0])
    finally:
        stop_node(proc, signal.SIGINT)


VIEWER_CMD = re.compile(r"(?:bin/|`)rerun(?=[ `])((?: [^`\n\"]*)?)")
OFFLINE_TOOLS = ("rrd", "mcap")  # `rerun rrd verify`, `rerun mcap check`: no socket


def test_every_documented_rerun_viewer_command_binds_loopback() -> None:
    docs = [REPO / "README.md", REPO / "Makefile", REPO / "bags" / "README.md",
            *sorted((REPO / "docs").glob("*.md"))]
    seen = 0
    for doc in docs:
        for m in VIEWER_CMD.finditer(doc.read_text(encoding="utf-8")):
            args = m.group(1).split()
            if args and args[0] in OFFLINE_TOOLS:
                continue
            seen += 1
            assert "--bind 127.0.0.1" in m.group(0), f"{doc.name}: {m.group(0)!r}"
    assert seen >= 4
