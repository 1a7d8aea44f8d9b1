"""A bare rclpy relay for bench/node_latency.py: WeightOnBit in, the same message out.

It measures the raw rclpy publish -> receive path (two hops, same QoS, same executor) that
the advisor's end-to-end latency is compared with.
"""

from __future__ import annotations

import signal
import sys
import threading

import rclpy
from bha_advisor_msgs.msg import WeightOnBit
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from bha_advisor.ros.profiles import input_qos


def main() -> int:
    stop = threading.Event()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = Node("bench_echo")
    pub = node.create_publisher(WeightOnBit, "echo_out", input_qos(100))
    node.create_subscription(WeightOnBit, "echo_in", pub.publish, input_qos(100))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("ready", flush=True)
    while not stop.is_set():
        ex.spin_once(timeout_sec=0.1)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
