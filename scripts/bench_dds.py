#!/usr/bin/env python3
"""What one message costs on this machine: the CPU time of publishing and of receiving a raw 7-joint
JointState at 500 Hz, between two processes and within one (composition), and of the same as an
rclpy message object.

This bounds the graph's speed when its nodes run as separate processes: every delivery wakes the
receiving process (a Fast DDS transport thread, then the executor's thread), which costs far more
than the message itself on a virtual machine. Prints and saves JSON (default
bench_results/bench_dds.json).

    python scripts/bench_dds.py [--rate HZ] [--seconds S]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from benchlib import machine, save

TOPIC = "bench_dds/joints"


def _qos():
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def subscriber(seconds: float, raw: bool) -> None:
    """The receiving process: an EventsExecutor with one subscription, as the package's nodes spin."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_dds_subscriber")
    node.create_subscription(JointState, TOPIC, lambda _: None, _qos(), raw=raw)
    executor = EventsExecutor()
    executor.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    os._exit(0)


def _cpu(pid: int) -> float:
    import psutil

    times = psutil.Process(pid).cpu_times()
    return times.user + times.system


def _paced(publish, rate: float, count: int) -> None:
    period, deadline = 1.0 / rate, time.perf_counter()
    for _ in range(count):
        publish()
        deadline += period
        delay = deadline - time.perf_counter()
        if delay > 0.0:
            time.sleep(delay)


def inter_process(rate: float, seconds: float, raw: bool) -> dict:
    """us of CPU per message in the publisher and in the subscriber process, idle loop subtracted."""
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    child = subprocess.Popen(
        [sys.executable, __file__, "--subscriber", "--seconds", str(3 * seconds + 20)] + (["--raw"] if raw else [])
    )
    rclpy.init()
    node = rclpy.create_node("bench_dds_publisher")
    publisher = node.create_publisher(JointState, TOPIC, _qos())
    deadline = time.monotonic() + 20.0
    while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    msg = JointState(name=[f"j{i}" for i in range(7)], position=[0.1] * 7, velocity=[0.2] * 7, effort=[0.3] * 7)
    data = serialize_message(msg)
    count = int(rate * seconds)
    result = {}
    for label, publish in (("idle", lambda: None), ("message", lambda: publisher.publish(data if raw else msg))):
        own, other = _cpu(os.getpid()), _cpu(child.pid)
        _paced(publish, rate, count)
        result[label] = ((_cpu(os.getpid()) - own) / count * 1e6, (_cpu(child.pid) - other) / count * 1e6)
    child.kill()
    node.destroy_node()
    rclpy.shutdown()
    return {
        "publisher_us_per_message": result["message"][0] - result["idle"][0],
        "subscriber_us_per_message": result["message"][1] - result["idle"][1],
        "idle_loop_us": result["idle"][0],
    }


def intra_process(count: int) -> dict:
    """us per message, publish and callback, both nodes on one EventsExecutor (composition)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    rclpy.init()
    a, b = rclpy.create_node("bench_dds_a"), rclpy.create_node("bench_dds_b")
    got = [0]
    b.create_subscription(JointState, TOPIC, lambda _: got.__setitem__(0, got[0] + 1), _qos(), raw=True)
    publisher = a.create_publisher(JointState, TOPIC, _qos())
    executor = EventsExecutor()
    executor.add_node(a)
    executor.add_node(b)
    while publisher.get_subscription_count() < 1:
        executor.spin_once(timeout_sec=0.05)
    data = serialize_message(JointState(name=[f"j{i}" for i in range(7)], position=[0.1] * 7))
    start = time.process_time()
    for i in range(count):
        publisher.publish(data)
        while got[0] <= i:
            executor.spin_once(timeout_sec=0.01)
    cost = (time.process_time() - start) / count * 1e6
    rclpy.shutdown()
    return {"us_per_message_publish_and_callback": cost}


def _in_subprocess(call: str) -> dict:
    """``call`` (an expression of this module) in a fresh interpreter: rclpy is initialised once per process."""
    code = f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import bench_dds; "
    code += f"print(json.dumps(bench_dds.{call}))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=500.0)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--output", type=Path, default=Path("bench_results/bench_dds.json"))
    parser.add_argument("--subscriber", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", "99")
    if args.subscriber:
        subscriber(args.seconds, args.raw)
        return
    result = {"benchmark": "dds message cost", "machine": machine(), "rate_hz": args.rate}
    result["two_processes_raw"] = _in_subprocess(f"inter_process({args.rate}, {args.seconds}, True)")
    result["two_processes_message_objects"] = _in_subprocess(f"inter_process({args.rate}, {args.seconds}, False)")
    result["one_process_raw"] = _in_subprocess("intra_process(5000)")
    save(result, args.output)


if __name__ == "__main__":
    main()
