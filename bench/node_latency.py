"""Advisor node latency and throughput across processes, against raw rclpy, same run.

Prints, for the SingleThreadedExecutor and the EventsExecutor (node parameter ``executor``):
  * end-to-end latency, WOB publish -> advisory receive, at 100 Hz (median, p99);
  * raw rclpy latency of the same message over the same two-hop path through a bare relay
    process (bench/echo_node.py), at 100 Hz (median, p99), and the ratios (target p99 <= 1.5);
  * the highest sustained input rate the node keeps up with (target >= 2 kHz): >= 99 % of the
    inputs answered and no growing backlog (median latency of the last quarter < 20 ms);
  * the node's time to ready (target <= 1 s): process start -> its "ready" log line, and
    process start -> the first (latched) advisory received here.
Latency uses one clock: the publish time goes into header.stamp (CLOCK_REALTIME, same host)
and comes back in the advisory's wob_stamp.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from bha_advisor_msgs.msg import Advisory, SurveyStation, WeightOnBit
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from bha_advisor.ros.profiles import SURVEY_QOS, input_qos
from bha_advisor.units import NS_PER_S

REPO = Path(__file__).resolve().parents[1]
NODE = Path(sys.executable).with_name("bha_advisor_node")
PARAMS = REPO / "bha_advisor" / "config" / "advisor_params.yaml"
LAT_RATE_HZ = 100.0
LAT_SAMPLES = 1000
RATES_HZ = (500, 1000, 2000, 3000, 4000, 6000, 8000)
RATE_RUN_S = 2.0
KEEP_UP_FRACTION = 0.99
BACKLOG_MEDIAN_S = 0.020
READY_TIMEOUT_S = 20.0
ADVISORY_DEPTH = 1000  # qos.advisory_depth for the bench: keep every advisory, not only the latest
P99_RATIO_TARGET = 1.5
RATE_TARGET_HZ = 2000.0
READY_TARGET_S = 1.0


def pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))]


class Bench:
    def __init__(self) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = Node("latency_bench", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.recv: list[tuple[int, int]] = []  # (receive ns, sent ns)
        self.lock = threading.Lock()
        self.wob = self.node.create_publisher(WeightOnBit, "wob", input_qos(100))
        self.survey = self.node.create_publisher(SurveyStation, "survey", SURVEY_QOS)
        self.echo = self.node.create_publisher(WeightOnBit, "echo_in", input_qos(100))
        deep = QoSProfile(depth=ADVISORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(Advisory, "advisory", self._on_adv, deep)
        self.node.create_subscription(WeightOnBit, "echo_out", self._on_echo, input_qos(100))
        self.first_advisory_ns: int | None = None

    def _on_adv(self, m: Advisory) -> None:
        now = time.time_ns()
        if self.first_advisory_ns is None:
            self.first_advisory_ns = now
        sent = m.wob_stamp.sec * NS_PER_S + m.wob_stamp.nanosec
        with self.lock:
            self.recv.append((now, sent))

    def _on_echo(self, m: WeightOnBit) -> None:
        now = time.time_ns()
        with self.lock:
            self.recv.append((now, m.header.stamp.sec * NS_PER_S + m.header.stamp.nanosec))

    def spin_until(self, pred, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if pred():
                return True
            self.ex.spin_once(timeout_sec=0.005)
        return bool(pred())

    def _msg(self, k: int) -> WeightOnBit:
        now = time.time_ns()
        m = WeightOnBit(wob_n=150e3 + (k % 1000), bit_depth_m=float("nan"))
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(now, NS_PER_S)
        return m

    def run(self, pub, rate_hz: float, n: int) -> tuple[list[float], int]:  # type: ignore[no-untyped-def]
        """Publish n messages at rate_hz from a thread; return latencies (s) and answers."""
        with self.lock:
            self.recv.clear()
        period = 1.0 / rate_hz

        def publisher() -> None:
            # sleep-paced (releases the GIL: a busy wait would starve the receiving thread)
            t0 = time.perf_counter()
            for k in range(n):
                delay = t0 + k * period - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                pub.publish(self._msg(k))

        th = threading.Thread(target=publisher)
        th.start()
        while th.is_alive():
            self.ex.spin_once(timeout_sec=0.01)
        self.spin_until(lambda: len(self.recv) >= n, 2.0)
        with self.lock:
            lat = [(r - s) / NS_PER_S for r, s in self.recv]
        return lat, len(lat)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def start(cmd: list[str]) -> tuple[subprocess.Popen[str], float]:
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return proc, t0


def wait_line(proc: subprocess.Popen[str], needle: str, timeout_s: float) -> float | None:
    end = time.monotonic() + timeout_s
    assert proc.stdout is not None
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            return None
        if needle in line:
            return time.monotonic()
    return None


def stop(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(2)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)


def measure_executor(b: Bench, executor: str) -> dict[str, object]:
    proc, t0 = start([str(NODE), "--ros-args", "--params-file", str(PARAMS), "-p", f"executor:={executor}",
                        "-p", f"qos.advisory_depth:={ADVISORY_DEPTH}"])
    out: dict[str, object] = {"executor": executor}
    try:
        t_ready = wait_line(proc, "ready:", READY_TIMEOUT_S)
        out["ready_log_s"] = None if t_ready is None else t_ready - t0
        b.first_advisory_ns = None
        got = b.spin_until(lambda: b.first_advisory_ns is not None, READY_TIMEOUT_S)
        out["first_advisory_s"] = (time.monotonic() - t0) if got else None
        threading.Thread(target=lambda: [None for _ in iter(proc.stdout.readline, "")],  # type: ignore[union-attr]
                         daemon=True).start()  # drain the node's log
        b.spin_until(lambda: b.wob.get_subscription_count() > 0, 10.0)
        s = SurveyStation(md_m=1000.0, inclination_rad=0.3927, azimuth_rad=1.0)
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(time.time_ns(), NS_PER_S)
        b.survey.publish(s)
        lat, n = b.run(b.wob, 20.0, 20)  # warm-up
        lat, n = b.run(b.wob, LAT_RATE_HZ, LAT_SAMPLES)
        if n < LAT_SAMPLES // 2:
            out["error"] = f"only {n} of {LAT_SAMPLES} inputs answered"
            return out
        out["e2e_median_ms"] = statistics.median(lat) * 1e3
        out["e2e_p99_ms"] = pct(lat, 0.99) * 1e3
        best = 0
        for rate in RATES_HZ:
            count = int(rate * RATE_RUN_S)
            lat, n = b.run(b.wob, rate, count)
            tail = lat[-max(1, len(lat) // 4):]
            ok = n >= KEEP_UP_FRACTION * count and statistics.median(tail) < BACKLOG_MEDIAN_S
            out[f"rate_{rate}"] = (n / count, statistics.median(tail) * 1e3 if tail else float("nan"), ok)
            if not ok:
                break
            best = rate
        out["sustained_hz"] = best
    finally:
        stop(proc)
    return out


def main() -> int:
    tmp = tempfile.mkdtemp(prefix="bha_bench_")
    os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_LOG_DIR", tmp)
    b = Bench()
    try:
        echo, _ = start([sys.executable, str(REPO / "bench" / "echo_node.py")])
        wait_line(echo, "ready", READY_TIMEOUT_S)
        b.spin_until(lambda: b.echo.get_subscription_count() > 0, 10.0)
        b.run(b.echo, 20.0, 20)
        raw, n = b.run(b.echo, LAT_RATE_HZ, LAT_SAMPLES)
        stop(echo)
        raw_med, raw_p99 = statistics.median(raw) * 1e3, pct(raw, 0.99) * 1e3
        print(f"raw rclpy relay (two hops), {LAT_RATE_HZ:.0f} Hz, {n} msgs: "
              f"median {raw_med:.3f} ms, p99 {raw_p99:.3f} ms")
        for executor in ("single", "events"):
            r = measure_executor(b, executor)
            print(f"\n[{executor} executor]")
            ready = r.get("ready_log_s")
            first = r.get("first_advisory_s")
            print(f"  time to ready: 'ready' log {ready if ready is None else f'{ready:.3f} s'}, "
                  f"first advisory {first if first is None else f'{first:.3f} s'} "
                  f"(target <= {READY_TARGET_S:g} s)")
            if "error" in r or "e2e_median_ms" not in r:
                print(f"  end-to-end: {r.get('error', 'no advisories answered')}")
                continue
            med, p99 = float(r["e2e_median_ms"]), float(r["e2e_p99_ms"])  # type: ignore[arg-type]
            print(f"  end-to-end WOB -> advisory, {LAT_RATE_HZ:.0f} Hz: "
                  f"median {med:.3f} ms, p99 {p99:.3f} ms")
            print(f"  ratio to raw: median {med / raw_med:.2f}, p99 {p99 / raw_p99:.2f} "
                  f"(target p99 <= {P99_RATIO_TARGET:g})")
            for rate in RATES_HZ:
                if f"rate_{rate}" in r:
                    frac, tail_ms, ok = r[f"rate_{rate}"]  # type: ignore[misc]
                    print(f"  {rate:5d} Hz: answered {frac * 100:5.1f} %, last-quarter median latency "
                          f"{tail_ms:7.2f} ms -> {'keeps up' if ok else 'falls behind'}")
            print(f"  highest sustained input rate: {r['sustained_hz']} Hz "
                  f"(target >= {RATE_TARGET_HZ:.0f} Hz)")
    finally:
        b.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
