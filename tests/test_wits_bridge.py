"""The WITS bridge node on real DDS with real TCP sockets, a real file and a real pseudo-terminal."""

from __future__ import annotations

import calendar
import math
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from bha_advisor_msgs.msg import SteeringCommand, SurveyStation, WeightOnBit
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rosutil import Harness

from bha_advisor.params.table import ParameterError
from bha_advisor.rig.wits import NS_PER_S, WitsItem, serialize, time_values
from bha_advisor.ros.profiles import SURVEY_QOS, input_qos
from bha_advisor.ros.wits_bridge import DIAGNOSTIC_NAME, WitsBridge, heartbeat_frame

BRIDGE_EXE = Path(sys.executable).with_name("bha_advisor_wits_bridge")
T0_NS = calendar.timegm((2026, 12, 13, 8, 0, 0, 0, 0, 0)) * NS_PER_S


def _timed(code_rec: str, stamp_ns: int, *items: tuple[str, float | None]) -> bytes:
    d, t = time_values(stamp_ns)
    return serialize([WitsItem(code_rec + "05", d), WitsItem(code_rec + "06", t),
                      *(WitsItem(c, v) for c, v in items)])


def rig_frames() -> bytes:
    """A stream with good frames, a vendor header, garbage, an unknown code and nulls."""
    return b"".join([
        b"1984PASON/EDR\r\n",
        _timed("01", T0_NS, ("0108", 3650.4), ("0116", 12.5), ("0121", 20000.0)),  # 0121 SPPA: unmapped
        _timed("80", T0_NS + NS_PER_S, ("8010", 40.0), ("8011", 90.0)),
        b"&&\r\n0116abc\r\n!!\r\n",  # garbled: a non-numeric value
        _timed("01", T0_NS + 2 * NS_PER_S, ("0108", 3650.5), ("0116", None)),  # WOB missing
        _timed("07", T0_NS + 3 * NS_PER_S, ("0708", 3600.0), ("0713", 30.0), ("0715", 45.0)),
        _timed("07", T0_NS + 4 * NS_PER_S, ("0708", 3600.0), ("0713", 30.0), ("0715", 45.0)),  # repeat
        _timed("01", T0_NS + 5 * NS_PER_S, ("0108", 3650.6), ("0116", 13.0)),
    ]).replace(b"-9999\r\n", b"-9999.00\r\n")


class Collector:
    """Subscriptions of the bridge's outputs on a harness node."""

    def __init__(self, h: Harness) -> None:
        self.wob: list[WeightOnBit] = []
        self.steer: list[SteeringCommand] = []
        self.survey: list[SurveyStation] = []
        self.diag: list[DiagnosticArray] = h.diagnostics
        h.node.create_subscription(WeightOnBit, "wob", self.wob.append, input_qos(100))
        h.node.create_subscription(SteeringCommand, "rss_command", self.steer.append, input_qos(100))
        h.node.create_subscription(SurveyStation, "survey", self.survey.append, SURVEY_QOS)

    def bridge_status(self) -> list[tuple[int, str, dict[str, str]]]:
        return [(st.level[0], st.message, {kv.key: kv.value for kv in st.values})
                for d in self.diag for st in d.status if st.name == DIAGNOSTIC_NAME]


class OneShotServer:
    """A real TCP server on loopback: sends ``data`` to each client, records what it receives."""

    def __init__(self, data: bytes, hold_s: float = 0.5, port: int = 0) -> None:
        self.data = data
        self.hold_s = hold_s
        self.received = b""
        self.clients = 0
        self.sock = socket.socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", port))
        self.sock.listen(1)
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            self.clients += 1
            conn.settimeout(0.05)
            conn.sendall(self.data)
            end = time.monotonic() + self.hold_s
            while time.monotonic() < end and not self.stop.is_set():
                try:
                    got = conn.recv(4096)
                except TimeoutError:
                    continue
                if not got:
                    break
                self.received += got
            conn.close()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self.sock.close()


@pytest.fixture
def harness() -> Iterator[Harness]:
    h = Harness("wits_harness")
    yield h
    h.close()


def _bridge(h: Harness, **params: object) -> WitsBridge:
    b = WitsBridge(context=h.context, parameter_overrides=[Parameter(k.replace("__", "."), value=v)
                                                           for k, v in params.items()])
    h.add(b)
    return b


def test_tcp_frames_become_si_samples_with_wits_stamps_and_counted_skips(harness: Harness) -> None:
    h = harness
    col = Collector(h)
    srv = OneShotServer(rig_frames(), hold_s=30.0)
    bridge = _bridge(h, wits__port=srv.port)
    try:
        assert h.wait_for(lambda: len(col.wob) >= 2 and len(col.steer) >= 1 and len(col.survey) >= 1, 20.0)
        h.spin_for(0.5)
        assert h.wait_for(lambda: any(v.get("frames") == "6" for _, _, v in col.bridge_status()), 5.0)
    finally:
        bridge.destroy_node()
        srv.close()
    w0, w1 = col.wob
    assert (w0.header.stamp.sec, w0.header.stamp.nanosec) == (T0_NS // NS_PER_S, 0)
    assert w0.wob_n == pytest.approx(125_000.0, rel=1e-12) and w0.bit_depth_m == pytest.approx(3650.4)
    assert w1.wob_n == pytest.approx(130_000.0, rel=1e-12) and w1.header.stamp.sec == T0_NS // NS_PER_S + 5
    (s,) = col.steer
    assert s.force_n == pytest.approx(0.40 * 7500.0, rel=1e-12)
    assert s.toolface_rad == pytest.approx(math.pi / 2)
    assert s.header.stamp.sec == T0_NS // NS_PER_S + 1
    (sv,) = col.survey  # the repeated survey depth is not published again
    assert sv.md_m == 3600.0 and sv.inclination_rad == pytest.approx(math.radians(30.0), rel=1e-15)
    assert sv.header.stamp.sec == T0_NS // NS_PER_S + 3
    level, _, v = [x for x in col.bridge_status() if x[2].get("frames") == "6"][-1]
    assert level == 0 and v["connected"] == "true"
    assert v["garbled"] == "1" and v["unknown_items"] == "1" and v["unknown_codes"] == "0121"
    assert v["stray_lines"] == "1" and v["missing.wob"] == "1" and v["survey_repeats"] == "1"
    assert float(v["last_frame_age_s"]) >= 0.0


def test_lost_link_is_warn_then_error_then_reconnects(harness: Harness) -> None:
    h = harness
    col = Collector(h)
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # a port with nobody listening
    bridge = _bridge(h, wits__port=port, wits__error_after_s=1.5, wits__reconnect_min_s=0.1,
                     wits__reconnect_max_s=0.4)
    srv = None
    try:
        assert h.wait_for(lambda: any(lv == 1 and "down" in m for lv, m, _ in col.bridge_status()), 10.0)
        assert h.wait_for(lambda: any(lv == 2 and "down" in m for lv, m, _ in col.bridge_status()), 10.0)
        srv = OneShotServer(_timed("01", T0_NS, ("0116", 10.0)), hold_s=0.3, port=port)
        assert h.wait_for(lambda: len(col.wob) >= 2, 20.0)  # served, dropped, reconnected, served again
        assert h.wait_for(lambda: any(v.get("connected") == "true" for _, _, v in col.bridge_status()), 5.0)
        assert h.wait_for(lambda: any(int(v.get("reconnects", "0")) >= 1 for _, _, v in col.bridge_status()),
                          5.0)
    finally:
        bridge.destroy_node()
        if srv is not None:
            srv.close()
    assert srv is not None and srv.clients >= 2
    assert all(m.wob_n == pytest.approx(100_000.0) for m in col.wob)


def test_heartbeat_is_sent_periodically_and_a_silent_link_is_warn(harness: Harness) -> None:
    h = harness
    col = Collector(h)
    srv = OneShotServer(b"", hold_s=30.0)
    bridge = _bridge(h, wits__port=srv.port, wits__heartbeat_period_s=0.2, wits__stale_after_s=0.5)
    try:
        assert h.wait_for(lambda: srv.received.count(b"&&\r\n0111-9999\r\n!!\r\n") >= 3, 10.0)
        assert h.wait_for(lambda: any(lv == 1 and v["connected"] == "true" and "no WITS frame" in m
                                      for lv, m, v in col.bridge_status()), 10.0)
    finally:
        bridge.destroy_node()
        srv.close()
    assert heartbeat_frame("0111-9999") == b"&&\r\n0111-9999\r\n!!\r\n"


def test_file_source_reads_through_the_same_parser(harness: Harness, tmp_path: Path) -> None:
    h = harness
    col = Collector(h)
    f = tmp_path / "rig.wits"
    f.write_bytes(rig_frames())
    bridge = _bridge(h, wits__source="file", wits__file=str(f))
    try:
        assert h.wait_for(lambda: len(col.wob) == 2 and len(col.steer) == 1 and len(col.survey) == 1, 20.0)
        assert h.wait_for(lambda: any("end" in m for _, m, _ in col.bridge_status()), 5.0)
    finally:
        bridge.destroy_node()


def test_a_missing_file_is_error_not_a_crash(harness: Harness, tmp_path: Path) -> None:
    h = harness
    col = Collector(h)
    bridge = _bridge(h, wits__source="file", wits__file=str(tmp_path / "missing.wits"))
    try:
        assert h.wait_for(lambda: any(lv == 2 and "cannot open the WITS source" in m and "missing.wits" in m
                                      for lv, m, _ in col.bridge_status()), 10.0)
    finally:
        bridge.destroy_node()


def test_serial_source_on_a_pseudo_terminal(harness: Harness) -> None:
    h = harness
    col = Collector(h)
    master, slave = os.openpty()
    try:
        bridge = _bridge(h, wits__source="serial", wits__serial_port=os.ttyname(slave), wits__baud=9600)
        try:
            # the port is open: pyserial discards input that came before it opened the port
            assert h.wait_for(lambda: any(v["connected"] == "true" for _, _, v in col.bridge_status()), 20.0)
            os.write(master, rig_frames())
            assert h.wait_for(lambda: len(col.wob) == 2 and len(col.survey) == 1, 20.0)
        finally:
            bridge.destroy_node()
    finally:
        os.close(master)
        os.close(slave)
    assert col.wob[0].wob_n == pytest.approx(125_000.0, rel=1e-12)


@pytest.mark.parametrize("args,words", [
    (["-p", "wits.source:=carrier_pigeon"], "wits.source"),
    (["-p", "wits.heartbeat_items:=hello"], "wits.heartbeat_items"),
    (["-p", "wits.port:=70000"], "wits.port"),
    (["-p", "wits.map_file:=/nonexistent/map.yaml"], "cannot be read"),
    (["-p", "wits.hots:=10.0.0.5"], "'wits.hots'"),  # a typo: refused, naming it and the right name
    (["-p", "bha_advisor_wits_bridge:wits.prot:=5001"], "did you mean wits.port?"),
])
def test_bad_settings_exit_2_with_one_line(args: list[str], words: str) -> None:
    r = subprocess.run([str(BRIDGE_EXE), "--ros-args", *args], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ), check=False)
    assert r.returncode == 2, r.stdout + r.stderr
    assert words in r.stderr and "Traceback" not in r.stderr


def test_bad_map_content_exits_2_naming_the_key(tmp_path: Path) -> None:
    m = tmp_path / "map.yaml"
    m.write_text('codes:\n  "0116": {field: wob, unit: PSI}\n', encoding="utf-8")
    r = subprocess.run([str(BRIDGE_EXE), "--ros-args", "-p", f"wits.map_file:={m}"], capture_output=True,
                       text=True, timeout=60, env=dict(os.environ), check=False)
    assert r.returncode == 2 and "codes.0116.unit" in r.stderr and "'PSI'" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_nan_full_binary_and_truncated_stream_is_counted_never_raised(harness: Harness,
                                                                      tmp_path: Path) -> None:
    h = harness
    col = Collector(h)
    nan_frame = b"&&\r\n0105261213\r\n0106080000\r\n0116nan\r\n0108NaN\r\n!!\r\n"
    noise = bytes(b for b in os.urandom(20000) if b not in b"&!")
    f = tmp_path / "bad.wits"
    f.write_bytes(nan_frame * 50 + noise + b"\r\n"
                  + _timed("01", T0_NS, ("0116", 10.0)) + b"&&\r\n0116")  # truncated at the end
    bridge = _bridge(h, wits__source="file", wits__file=str(f))
    try:
        assert h.wait_for(lambda: any("end" in m for _, m, _ in col.bridge_status()), 20.0)
        h.spin_for(0.3)
    finally:
        bridge.destroy_node()
    assert [m.wob_n for m in col.wob] == [pytest.approx(100_000.0)]  # only the one good frame
    _, _, v = [x for x in col.bridge_status() if "end" in x[1]][-1]
    assert int(v["garbled"]) >= 51  # 50 NaN frames and the truncated one (plus what the noise held)
    assert v["frames"] == "1" and v["publish_errors"] == "0"


def test_stdin_source_in_the_console_script(harness: Harness) -> None:
    h = harness
    col = Collector(h)
    proc = subprocess.Popen([str(BRIDGE_EXE), "--ros-args", "-p", "wits.source:=file"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ))
    try:
        # the harness publishes on these topics too: wait for the bridge's own publishers
        assert h.wait_for(lambda: h.node.count_publishers("/wob") >= 2
                          and h.node.count_publishers("/survey") >= 2, 20.0)
        h.spin_for(1.0)  # let the bridge's publishers match this subscriber
        assert proc.stdin is not None
        proc.stdin.write(rig_frames())
        proc.stdin.flush()
        assert h.wait_for(lambda: len(col.wob) == 2 and len(col.steer) == 1 and len(col.survey) == 1, 20.0)
        assert proc.stdin is not None
        proc.stdin.close()  # the end of the stream
        assert h.wait_for(lambda: any("end" in m for _, m, _ in col.bridge_status()), 10.0)
    finally:
        proc.send_signal(2)
        proc.wait(20)
    assert proc.stderr is not None
    err = proc.stderr.read()
    assert proc.returncode == 0 and b"Traceback" not in err, err


def test_unknown_wits_parameters_are_refused_by_name(harness: Harness, tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"wits\.hots.*did you mean wits\.host"):
        WitsBridge(context=harness.context, parameter_overrides=[Parameter("wits.hots", value="10.0.0.5")])
    params = tmp_path / "bridge.yaml"
    params.write_text("/**:\n  ros__parameters:\n    wits:\n      source: file\n      fiel: x.wits\n"
                      "    assembly:\n      length_m: 9.0\n", encoding="utf-8")  # the advisor's: not judged
    with pytest.raises(ParameterError, match=r"wits\.fiel") as ei:
        WitsBridge(context=harness.context, argv=["x", "--ros-args", "--params-file", str(params)])
    assert ei.value.value == str(params)
    # another node's -p is not the bridge's; a known name passes
    b = WitsBridge(context=harness.context, argv=["x", "--ros-args", "-p", "other_node:wits.hots:=1",
                                                    "-p", "wits.source:=file"],
                   parameter_overrides=[Parameter("wits.source", value="file"),
                                        Parameter("wits.file", value=str(tmp_path / "none.wits"))])
    b.destroy_node()


def test_a_fifo_as_map_file_is_refused_without_waiting(tmp_path: Path) -> None:
    fifo = tmp_path / "map.fifo"
    os.mkfifo(fifo)
    r = subprocess.run([str(BRIDGE_EXE), "--ros-args", "-p", f"wits.map_file:={fifo}"], capture_output=True,
                       text=True, timeout=60, env=dict(os.environ), check=False)
    assert r.returncode == 2 and "FIFO" in r.stderr and str(fifo) in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def out_of_range_frames() -> bytes:
    """Values a rig should never send, each between good frames."""
    return b"".join([
        _timed("01", T0_NS, ("0108", 3650.4), ("0116", 1e308)),  # 1e308 KDN: inf N
        _timed("01", T0_NS + NS_PER_S, ("0108", -50.0), ("0116", 12.0)),  # a negative bit depth
        _timed("01", T0_NS + 2 * NS_PER_S, ("0108", 3650.5), ("0116", 12.5)),  # good
        _timed("07", T0_NS + 3 * NS_PER_S, ("0708", 1e308), ("0713", 30.0), ("0715", 45.0)),
        _timed("07", T0_NS + 4 * NS_PER_S, ("0708", -50.0), ("0713", 30.0), ("0715", 45.0)),
        _timed("07", T0_NS + 5 * NS_PER_S, ("0708", 3600.0), ("0713", 200.0), ("0715", 45.0)),
        _timed("07", T0_NS + 6 * NS_PER_S, ("0708", 3600.0), ("0713", 30.0), ("0715", 45.0)),  # good
        b"&&\r\n0105261213\r\n0106080007\r\n01161_5\r\n!!\r\n",  # Python float syntax: garbled
    ])


def test_out_of_range_values_are_dropped_by_name_never_published(harness: Harness, tmp_path: Path) -> None:
    h = harness
    col = Collector(h)
    f = tmp_path / "bad_values.wits"
    f.write_bytes(out_of_range_frames())
    bridge = _bridge(h, wits__source="file", wits__file=str(f))
    try:
        assert h.wait_for(lambda: len(col.wob) == 1 and len(col.survey) == 1, 20.0)
        assert h.wait_for(lambda: any(v.get("dropped.survey") == "3" for _, _, v in col.bridge_status()),
                          10.0)
        h.spin_for(0.3)
    finally:
        bridge.destroy_node()
    (w,) = col.wob
    assert w.wob_n == pytest.approx(125_000.0) and w.bit_depth_m == pytest.approx(3650.5)
    (sv,) = col.survey
    assert sv.md_m == 3600.0 and sv.inclination_rad == pytest.approx(math.radians(30.0))
    _, _, v = [x for x in col.bridge_status() if x[2].get("dropped.survey") == "3"][-1]
    assert v["dropped.wob"] == "2" and v["dropped.steering"] == "0" and v["garbled"] == "1"
    assert "survey.inclination_rad=3.49066" in v["last_dropped"]
    assert "code 0713 = 200.0 DEG" in v["last_dropped"]
    assert any(lv == 1 and "dropped out of range" in m for lv, m, _ in col.bridge_status())


def test_a_frame_cut_by_a_lost_link_is_never_applied(harness: Harness) -> None:
    h = harness
    col = Collector(h)
    good = _timed("01", T0_NS, ("0108", 3650.4), ("0116", 12.5))
    cut = _timed("07", T0_NS + NS_PER_S, ("0713", 31.0), ("0715", 46.0), ("0708", 3630.0))
    cut = cut[:cut.index(b"0708")]  # the link drops before the survey's depth and its '!!'
    srv = OneShotServer(good + cut, hold_s=0.0)
    bridge = _bridge(h, wits__port=srv.port, wits__reconnect_min_s=0.05)
    try:
        assert h.wait_for(lambda: srv.clients >= 3 and len(col.wob) >= 3, 30.0)
        assert h.wait_for(lambda: any(int(v.get("garbled", "0")) >= 2 for _, _, v in col.bridge_status()),
                          10.0)
    finally:
        bridge.destroy_node()
        srv.close()
    assert col.survey == []  # the cut survey record never reached the advisor, on any connection
    assert {round(m.wob_n) for m in col.wob} == {125_000}
