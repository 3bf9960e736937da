#!/usr/bin/env python3
"""Benchmark of robot_driver with the minimal controller in a second process.

(1) realtime at 500 Hz and 1 kHz: p50/p99 state-to-command latency (whole run, 10 us
resolution), missed-cycle fraction, CPU per process; (2) lockstep at 500 Hz: simulated
seconds per wall second. Targets: 1 kHz realtime < 0.5 % missed and p99 < 1 ms; lockstep
500 Hz >= 3x real time. Prints and saves JSON (default bench_results/bench_driver.json).

    python scripts/bench_driver.py [--seconds S] [--output PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

from ros_helpers import Probe, node_command, processes, ros_env  # noqa: E402


def _status(array: DiagnosticArray, name: str) -> dict[str, str] | None:
    for status in array.status:
        if status.name == f"robot_driver: {name}":
            return {kv.key: kv.value for kv in status.values}
    return None


def run(domain: int, seconds: float, synchronization: str, rate: float) -> dict:
    probe = Probe(domain, "bench_probe")
    diagnostics = probe.record(DiagnosticArray, "/diagnostics")
    env = ros_env(domain)
    driver = node_command(
        "robot_driver",
        "--params-file",
        str(ROOT / "config/robot_driver.yaml"),
        "-p",
        f"synchronization:={synchronization}",
        "-p",
        f"control_rate:={rate}",
        "-p",
        "lockstep_inputs:=[task_torque, nullspace_torque]",
        "-p",
        "diagnostics_period:=0.5",
    )
    log_dir = Path(tempfile.mkdtemp(prefix="bench_driver_"))
    with processes([driver, node_command("minimal_controller")], env, log_dir) as procs:
        probe.spin_until(
            lambda: bool(diagnostics) and _status(diagnostics[-1], "task_torque") is not None,
            60,
            "driver and controller",
        )
        probe.spin(2.0)  # warm-up
        handles = [psutil.Process(p.pid) for p in procs]
        for handle in handles:
            handle.cpu_percent(None)
        start_wall, start = time.monotonic(), dict(_status(diagnostics[-1], "robot"))
        start_task = dict(_status(diagnostics[-1], "task_torque"))
        probe.spin(seconds)
        cpu = [handle.cpu_percent(None) for handle in handles]
        wall = time.monotonic() - start_wall
        end, task = _status(diagnostics[-1], "robot"), _status(diagnostics[-1], "task_torque")
    probe.close()
    cycles = int(task["cycles"]) - int(start_task["cycles"])
    missed = int(task["missed_cycles"]) - int(start_task["missed_cycles"])
    sim = float(end["sim_time"]) - float(start["sim_time"])
    return {
        "synchronization": synchronization,
        "control_rate_hz": rate,
        "wall_s": wall,
        "cycles": cycles,
        "missed_fraction": missed / max(cycles, 1),
        "latency_p50_us_run": float(task["run_latency_p50_us"]),
        "latency_p99_us_run": float(task["run_latency_p99_us"]),
        "sim_seconds_per_wall_second": sim / wall,
        "cpu_percent": {"robot_driver": cpu[0], "minimal_controller": cpu[1]},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--output", type=Path, default=ROOT / "bench_results/bench_driver.json")
    parser.add_argument("--domain", type=int, default=170)
    args = parser.parse_args()
    results = {
        "realtime_500hz": run(args.domain, args.seconds, "realtime", 500.0),
        "realtime_1khz": run(args.domain + 1, args.seconds, "realtime", 1000.0),
        "lockstep_500hz": run(args.domain + 2, args.seconds, "lockstep", 500.0),
    }
    rt = results["realtime_1khz"]
    results["targets"] = {
        "realtime_1khz_missed_below_0.5pct": rt["missed_fraction"] < 0.005,
        "realtime_1khz_p99_below_1ms": rt["latency_p99_us_run"] < 1000.0,
        "lockstep_500hz_at_least_3x_realtime": results["lockstep_500hz"]["sim_seconds_per_wall_second"] >= 3.0,
    }
    results["machine"] = {"cpus": os.cpu_count(), "python": sys.version.split()[0]}
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
