"""Live WITS demo: a rig simulator, the WITS bridge and the advisor node, advisories printed as they come.

Runs three real processes on this machine, loopback only (TCP on 127.0.0.1, DDS discovery
limited to localhost):

    bha-advisor wits-serve BAG --port P --rate R --params FILE   (the "rig": a bag served as WITS0)
    bha_advisor_wits_bridge -p wits.port:=P -p actuator.force_max_n:=F   (WITS0 -> /wob, /rss_command,
                                                                          /survey)
    bha_advisor_node --ros-args --params-file FILE                 (-> /advisory)

and prints one line per advisory until the bag has been served: the bit depth, WOB, force,
build rate, the recommended force and the advice line. The params file is the bag's own
(``bags/<stem>_params.yaml``) when there is one, else the package's
(``bha_advisor/config/advisor_params.yaml``, the synthetic bag's true assembly); ``--params``
gives another, and the first line names the one used. ``make demo-live`` runs it on the
synthetic bag; ``--faults`` adds split frames, garbage, dropped connections and ``-9999``
values to the stream.
"""

from __future__ import annotations

import argparse
import random
import socket
import subprocess
import sys
import time
from pathlib import Path

from bha_advisor.params.config import CASE_STUDY_CONFIG
from bha_advisor.params.table import SPECS, read_params_file
from bha_advisor.ros.processes import isolated_environment, stop_processes

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
STARTUP_TIMEOUT_S = 30.0
DRAIN_S = 2.0  # s the advisories of the last frames get to arrive after wits-serve ends
KN = 1e3  # N per kN, the printed force unit


def bundled_params(bag: Path) -> tuple[Path, str]:
    """The params file a bag runs with, as replay chooses it, and where it came from."""
    own = bag.with_name(f"{bag.stem}_params.yaml")
    if own.is_file():
        return own, "the bag's own"
    return CASE_STUDY_CONFIG, "the package's, the synthetic bag's true assembly"


def bit_depth_text(bit_depth_m: float, survey_md_m: float, sensor_to_bit_m: float) -> str:
    """An advisory's bit depth: the rig's, else ``~`` and the survey md plus the sensor-to-bit
    distance (as the advisor takes it), else unknown."""
    if bit_depth_m == bit_depth_m:  # not NaN
        return f" {bit_depth_m:8.1f} m"
    if survey_md_m == survey_md_m:
        return f"~{survey_md_m + sensor_to_bit_m:8.1f} m"
    return f"{'?':>9} m"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bag", default=str(REPO / "bags" / "synthetic.mcap"))
    ap.add_argument("--rate", type=float, default=1200.0, help="time scale (default 1200: 10 h in 30 s)")
    ap.add_argument("--faults", action="store_true", help="inject stream faults")
    ap.add_argument("--every", type=int, default=1, help="print every n-th advisory (default all)")
    ap.add_argument("--params", default=None,
                    help="ROS params file (default: bags/<stem>_params.yaml, else the package's)")
    args = ap.parse_args()
    bag = Path(args.bag)
    params, origin = (Path(args.params), "given") if args.params else bundled_params(bag)
    values = read_params_file(params)  # the assembly in full, as the node requires
    for line in values.warnings():
        print(f"demo-live: warning: {line}", flush=True)
    force_max_n = float(values["actuator.force_max_n"])
    sensor_to_bit_m = float(values.get("advisor.sensor_to_bit_m", SPECS["advisor.sensor_to_bit_m"].default))
    print(f"demo-live: bag {bag}, params {params} ({origin}); 'bit' is the bit depth (~: survey md "
          "+ sensor to bit, the rig sent none)", flush=True)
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
        advice = str(a.advice)
        bit = bit_depth_text(a.bit_depth_m, a.survey_md_m, sensor_to_bit_m)
        print(f"{t}  status {a.status}  bit {bit}  WOB {a.wob_n / KN:6.1f} kN  "
              f"F {a.force_n / KN:+5.2f} kN  build {a.build_rate_deg_per_30m:+7.3f} deg/30m  "
              f"recommend {a.recommended_force_n / KN:+5.2f} kN"
              + (f"  | {advice}" if advice else "")
              + (f"  [{'; '.join(a.reasons)}]" if a.reasons else ""), flush=True)

    node.create_subscription(Advisory, "advisory", show, advisory_qos(1000))
    try:
        procs.append(subprocess.Popen([str(BIN / "bha_advisor_node"), "--ros-args", "--params-file",
                                       str(params)]))
        procs.append(subprocess.Popen([str(BIN / "bha_advisor_wits_bridge"), "--ros-args",
                                       "-p", f"wits.port:={port}", "-p", "wits.reconnect_max_s:=0.5",
                                       "-p", f"actuator.force_max_n:={force_max_n!r}"]))
        end = time.monotonic() + STARTUP_TIMEOUT_S
        while time.monotonic() < end and not (node.count_publishers("/wob")
                                              and node.count_subscribers("/wob")):
            rclpy.spin_once(node, timeout_sec=0.1)
        faults = ["--split", "--garbage-every", "7", "--drop-every", "1500", "--null-every", "13"] \
            if args.faults else []
        serve = subprocess.Popen([str(BIN / "bha-advisor"), "wits-serve", str(bag), "--port", str(port),
                                  "--rate", str(args.rate), "--params", str(params), *faults])
        procs.append(serve)
        while serve.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        end = time.monotonic() + DRAIN_S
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
