"""WITS0 codec throughput and WITS-to-advisory latency, side by side with their references.

Prints:
  * parser throughput (items/s) on a realistic stream (record 01 frames of 30 items, fed in
    4 KiB reads), alone and with the mapping's decode to samples; the serializer's; and
    the ratios to the target (50,000 items/s) and to a real rig (1 frame/s of 40 items);
  * end-to-end latency at 10 Hz frames, WITS frame sent on TCP -> bha_advisor_wits_bridge ->
    bha_advisor_node -> advisory received here (median, p99; target median < 5 ms), and,
    in the same run, the same WOB published straight on DDS into the node (no WITS), so the
    bridge's share is the difference.
Latency uses one clock: the send time goes into the frame's WITS DATE/TIME (to the µs) or
the header stamp, and comes back in the advisory's wob_stamp.
"""

from __future__ import annotations

import os
import random
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TARGET_ITEMS_PER_S = 50_000.0
RIG_ITEMS_PER_S = 40.0  # a real rig: about 1 frame/s of 20-40 items
FRAMES = 20_000
ITEMS_PER_FRAME = 30
CHUNK = 4096
LAT_HZ = 10.0
LAT_SAMPLES = 300
LAT_TARGET_MS = 5.0
NS = 1_000_000_000


def codec_bench() -> None:
    from bha_advisor.rig.wits import WitsItem, WitsParser, serialize, time_values
    from bha_advisor.rig.wits_map import WitsDecoder, load_map

    rng = random.Random(3)
    t0 = 1_800_000_000 * NS
    frames = []
    for k in range(FRAMES):
        d, t = time_values(t0 + k * NS)
        items = [WitsItem("0105", d), WitsItem("0106", t), WitsItem("0108", 1000.0 + k * 0.01),
                 WitsItem("0110", 1000.0 + k * 0.01), WitsItem("0116", round(rng.uniform(5, 20), 2))]
        items += [WitsItem(f"01{n:02d}", round(rng.uniform(0, 1e4), 2))
                  for n in range(20, 20 + ITEMS_PER_FRAME - 5)]
        frames.append(items)
    t_ser = time.perf_counter()
    wire = b"".join(serialize(f) for f in frames)
    t_ser = time.perf_counter() - t_ser
    n_items = FRAMES * ITEMS_PER_FRAME
    chunks = [wire[i:i + CHUNK] for i in range(0, len(wire), CHUNK)]
    wits_map = load_map()

    def parse(decode: bool, known: frozenset[str] | None) -> float:
        best = float("inf")
        for _ in range(3):
            p = WitsParser(known)
            dec = WitsDecoder(wits_map, 7500.0)
            t = time.perf_counter()
            n = 0
            for c in chunks:
                for e in p.feed(c):
                    n += 1
                    if decode:
                        dec.decode(e)  # type: ignore[arg-type]
            best = min(best, time.perf_counter() - t)
            assert n == FRAMES and p.stats.garbled == 0, (n, p.stats)
        return best

    t_all = parse(False, None)
    t_map = parse(False, wits_map.known)
    t_dec = parse(True, wits_map.known)
    print(f"WITS0 codec, {FRAMES} frames x {ITEMS_PER_FRAME} items = {n_items} items, "
          f"{len(wire) / 1e6:.1f} MB in {CHUNK} B reads (best of 3)")
    for name, t in (("parse, every code kept", t_all), ("parse, mapped codes only (others counted)", t_map),
                    ("parse + decode to samples", t_dec), ("serialize", t_ser)):
        rate = n_items / t
        print(f"  {name:<44} {rate:>12,.0f} items/s   {rate / TARGET_ITEMS_PER_S:6.1f}x target   "
              f"{rate / RIG_ITEMS_PER_S:>9,.0f}x a rig")


def pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))]


def latency_bench() -> None:
    from bha_advisor.ros.processes import isolated_environment, stop_processes

    isolated_environment(101 + os.getpid() % 100)  # before rclpy: loopback DDS, as the tests
    import rclpy
    from bha_advisor_msgs.msg import Advisory, SteeringCommand, SurveyStation, WeightOnBit
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from bha_advisor.rig.wits import WitsItem, serialize, time_values
    from bha_advisor.ros.profiles import SURVEY_QOS, input_qos

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]
    rclpy.init()
    node = Node("wits_latency_bench")
    recv: list[tuple[int, int]] = []
    lock = threading.Lock()

    def on_adv(m: Advisory) -> None:
        now = time.time_ns()
        with lock:
            recv.append((now, m.wob_stamp.sec * NS + m.wob_stamp.nanosec))

    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(Advisory, "advisory", on_adv, deep)
    wob_pub = node.create_publisher(WeightOnBit, "direct_wob", input_qos(100))
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([str(BIN / "bha_advisor_node"), "--ros-args", "-p", "qos.advisory_depth:=1000"],
                              **quiet),  # type: ignore[call-overload]
             subprocess.Popen([str(BIN / "bha_advisor_wits_bridge"), "--ros-args",
                               "-p", f"wits.port:={port}"], **quiet)]  # type: ignore[call-overload]
    # a second node for the direct DDS path: the same node, subscribed to direct_wob
    procs.append(subprocess.Popen([str(BIN / "bha_advisor_node"), "--ros-args",
                                   "-p", "qos.advisory_depth:=1000",
                                   "-r", "__node:=bha_advisor_direct", "-r", "wob:=direct_wob",
                                   "-r", "survey:=direct_survey", "-r", "rss_command:=direct_rss",
                                   "-r", "advisory:=direct_advisory"], **quiet))  # type: ignore[call-overload]
    direct: list[tuple[int, int]] = []

    def on_direct(m: Advisory) -> None:
        now = time.time_ns()
        with lock:
            direct.append((now, m.wob_stamp.sec * NS + m.wob_stamp.nanosec))

    node.create_subscription(Advisory, "direct_advisory", on_direct, deep)
    survey_pub = node.create_publisher(SurveyStation, "direct_survey", SURVEY_QOS)
    steer_pub = node.create_publisher(SteeringCommand, "direct_rss", input_qos(100))
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [rclpy.spin_once(node, timeout_sec=0.01)
                                               for _ in iter(lambda: stop.is_set(), True)], daemon=True)
    spinner.start()
    try:
        srv.settimeout(30.0)
        conn, _ = srv.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        end = time.monotonic() + 30.0
        while time.monotonic() < end and (wob_pub.get_subscription_count() == 0
                                          or node.count_subscribers("/wob") == 0):
            time.sleep(0.05)
        time.sleep(1.0)

        def frame(rec: str, *items: tuple[str, float]) -> bytes:
            d, t = time_values(time.time_ns())
            return serialize([WitsItem(rec + "05", d), WitsItem(rec + "06", t),
                              *(WitsItem(c, v) for c, v in items)])

        conn.sendall(frame("07", ("0708", 1000.0), ("0713", 22.5), ("0715", 45.0)))
        conn.sendall(frame("80", ("8010", 30.0), ("8011", 0.0)))
        now = time.time_ns()
        s = SurveyStation(md_m=1000.0, inclination_rad=0.3927, azimuth_rad=0.785)
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(now, NS)
        survey_pub.publish(s)
        c = SteeringCommand(force_n=2250.0, toolface_rad=0.0)
        c.header.stamp.sec, c.header.stamp.nanosec = divmod(now, NS)
        steer_pub.publish(c)
        time.sleep(0.5)
        with lock:
            recv.clear()
            direct.clear()
        period = 1.0 / LAT_HZ
        t0 = time.perf_counter()
        for k in range(LAT_SAMPLES):
            delay = t0 + k * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            wob_kdn = 15.0 + (k % 100) * 0.01  # a new value each frame: each one gives an advisory
            conn.sendall(frame("01", ("0108", 1000.0), ("0116", wob_kdn)))
            m = WeightOnBit(wob_n=wob_kdn * 1e4, bit_depth_m=1000.0)
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(time.time_ns(), NS)
            wob_pub.publish(m)
        time.sleep(1.0)
        conn.close()
    finally:
        stop.set()
        spinner.join(5)
        stop_processes(procs)
        node.destroy_node()
        rclpy.try_shutdown()
        srv.close()
    with lock:
        wits_lat = [(r - s) / 1e6 for r, s in recv]
        dds_lat = [(r - s) / 1e6 for r, s in direct]
    print(f"\nWITS-to-advisory latency at {LAT_HZ:g} Hz frames, {LAT_SAMPLES} frames, "
          "real processes on loopback")
    for name, lat in (("WITS TCP -> bridge -> node -> advisory", wits_lat),
                      ("same WOB straight on DDS -> node -> advisory", dds_lat)):
        if not lat:
            print(f"  {name:<46} no advisories received")
            continue
        print(f"  {name:<46} median {statistics.median(lat):6.2f} ms   p99 {pct(lat, 0.99):6.2f} ms   "
              f"({len(lat)} answered)")
    if wits_lat and dds_lat:
        m_w, m_d = statistics.median(wits_lat), statistics.median(dds_lat)
        print(f"  ratio WITS/DDS median {m_w / m_d:.2f}; WITS median / target {LAT_TARGET_MS:g} ms = "
              f"{m_w / LAT_TARGET_MS:.2f}")


def main() -> int:
    codec_bench()
    latency_bench()
    return 0


if __name__ == "__main__":
    sys.exit(main())
