"""Live WITS demo: a rig simulator, the WITS bridge and the advisor node, advisories printed as they come.

Runs three real processes on this machine, loopback only (TCP on 127.0.0.1, DDS discovery
limited to localhost):

    bha-advisor wits-serve BAG --port P --rate R    (the "rig": a bag served as WITS0)
    bha_advisor_wits_bridge -p wits.port:=P           (WITS0 -> /wob, /rss_command, /survey)
    bha_advisor_node                                  (-> /advisory)

and prints one line per advisory until the bag has been served. ``make demo-live`` runs it
on the synthetic bag; ``--faults`` adds split frames, garbage, dropped connections and
``-9999`` values to the stream.
"""

from __future__ import annotations

import argparse
import random
import socket
import subprocess
import sys
import time
from pathlib import Path

from bha_advisor.ros.processes import isolated_environment, stop_processes

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
STARTUP_TIMEOUT_S = 30.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", default=str(REPO / "bags" / "synthetic.mcap"))
    ap.add_argument("--rate", type=float, default=1200.0, help="time scale (default 1200: 10 h in 30 s)")
    ap.add_argument("--faults", action="store_true", help="inject stream faults")
    ap.add_argument("--every", type=int, default=1, help="print every n-th advisory (default all)")
    args = ap.parse_args()
    isolated_environment(random.randint(1, 100))

    import rclpy
    from bha_advisor_msgs.msg import Advisory
    from rclpy.node import Node

    from bha_advisor.ros.profiles import advisory_qos

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    procs: list[subprocess.Popen[bytes]] = []
    rclpy.init()
    node = Node("bha_advisor_demo_live")
    seen = [0]

    def show(a: Advisory) -> None:
        seen[0] += 1
        if seen[0] % args.every:
            return
        t = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(a.header.stamp.sec))
        print(f"{t}  status {a.status}  md {a.survey_md_m:8.1f} m  WOB {a.wob_n / 1e3:6.1f} kN  "
              f"F {a.force_n / 1e3:+5.2f} kN  build {a.build_rate_deg_per_30m:+7.3f} deg/30m  "
              f"recommend {a.recommended_force_n / 1e3:+5.2f} kN"
              + (f"  [{'; '.join(a.reasons)}]" if a.reasons else ""), flush=True)

    node.create_subscription(Advisory, "advisory", show, advisory_qos(1000))
    try:
        procs.append(subprocess.Popen([str(BIN / "bha_advisor_node")]))
        procs.append(subprocess.Popen([str(BIN / "bha_advisor_wits_bridge"), "--ros-args",
                                       "-p", f"wits.port:={port}", "-p", "wits.reconnect_max_s:=0.5"]))
        end = time.monotonic() + STARTUP_TIMEOUT_S
        while time.monotonic() < end and not (node.count_publishers("/wob")
                                              and node.count_subscribers("/wob")):
            rclpy.spin_once(node, timeout_sec=0.1)
        faults = ["--split", "--garbage-every", "7", "--drop-every", "1500", "--null-every", "13"] \
            if args.faults else []
        serve = subprocess.Popen([str(BIN / "bha-advisor"), "wits-serve", args.bag, "--port", str(port),
                                  "--rate", str(args.rate), *faults])
        procs.append(serve)
        while serve.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        print(f"demo-live: {seen[0]} advisories received; wits-serve exited with {serve.returncode}")
        return 0 if serve.returncode == 0 else 1
    except KeyboardInterrupt:
        return 130
    finally:
        stop_processes(procs)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
