#!/usr/bin/env python3
"""Benchmark of robot_driver with the minimal controller in a second process.

(1) realtime at 500 Hz and 1 kHz: p50/p99 state-to-command latency (whole run, 10 us
resolution), missed-cycle fraction, CPU per process and per cycle; (2) lockstep at 500 Hz:
simulated seconds per wall second. Targets: 1 kHz realtime < 0.5 % missed and p99 < 1 ms;
lockstep 500 Hz >= 3x real time. With ``--against REF`` the same is measured on a worktree of
REF (benchlib) and the ratios printed. Prints and saves JSON (default bench_results/bench_driver.json).

    python scripts/bench_driver.py [--seconds S] [--against REF] [--output PATH]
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

sys.path.insert(0, str(ROOT / "scripts"))
from benchlib import SourceTree, add_against_argument, machine, ratio, save, source_trees  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

from ros_helpers import Probe, processes, ros_env  # noqa: E402


def _status(array: DiagnosticArray, name: str) -> dict[str, str] | None:
    for status in array.status:
        if status.name == f"robot_driver: {name}":
            return {kv.key: kv.value for kv in status.values}
    return None


def run(tree: SourceTree, domain: int, seconds: float, synchronization: str, rate: float) -> dict:
    probe = Probe(domain, "bench_probe")
    diagnostics = probe.record(DiagnosticArray, "/diagnostics")
    env = tree.env(ros_env(domain))
    driver = tree.command(
        "robot_driver",
        "--ros-args",
        "--params-file",
        tree.config("robot_driver"),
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
    with processes([driver, tree.command("minimal_controller")], env, log_dir) as procs:
        probe.spin_until(
            lambda: bool(diagnostics) and _status(diagnostics[-1], "task_torque") is not None,
            60,
            "driver and controller",
        )
        probe.spin(2.0)  # warm-up
        handles = [psutil.Process(p.pid) for p in procs]
        cpu_start = [sum(handle.cpu_times()[:2]) for handle in handles]
        start_wall, start = time.monotonic(), dict(_status(diagnostics[-1], "robot"))
        start_task = dict(_status(diagnostics[-1], "task_torque"))
        probe.spin(seconds)
        cpu = [sum(handle.cpu_times()[:2]) - c for handle, c in zip(handles, cpu_start, strict=True)]
        wall = time.monotonic() - start_wall
        end, task = _status(diagnostics[-1], "robot"), _status(diagnostics[-1], "task_torque")
    probe.close()
    cycles = int(task["cycles"]) - int(start_task["cycles"])
    missed = int(task["missed_cycles"]) - int(start_task["missed_cycles"])
    sim = float(end["sim_time"]) - float(start["sim_time"])
    return {
        "tree": tree.label,
        "synchronization": synchronization,
        "control_rate_hz": rate,
        "wall_s": wall,
        "cycles": cycles,
        "missed_fraction": missed / max(cycles, 1),
        "latency_p50_us_run": float(task["run_latency_p50_us"]),
        "latency_p99_us_run": float(task["run_latency_p99_us"]),
        "sim_seconds_per_wall_second": sim / wall,
        "cpu_percent": {"robot_driver": cpu[0] / wall * 100, "minimal_controller": cpu[1] / wall * 100},
        "cpu_us_per_cycle": {
            "robot_driver": cpu[0] / max(cycles, 1) * 1e6,
            "minimal_controller": cpu[1] / max(cycles, 1) * 1e6,
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--output", type=Path, default=ROOT / "bench_results/bench_driver.json")
    parser.add_argument("--domain", type=int, default=170)
    add_against_argument(parser)
    args = parser.parse_args()
    trees = source_trees(args.against)
    configurations = {
        "realtime_500hz": ("realtime", 500.0),
        "realtime_1khz": ("realtime", 1000.0),
        "lockstep_500hz": ("lockstep", 500.0),
    }
    results: dict = {"benchmark": "driver", "machine": machine(), "trees": {t.label: t.commit for t in trees}}
    domain = args.domain
    for name, (synchronization, rate) in configurations.items():
        results[name] = {}
        for tree in trees:
            domain += 1
            results[name][tree.label] = run(tree, domain, args.seconds, synchronization, rate)
            print(name, tree.label, json.dumps(results[name][tree.label]), flush=True)
        if len(trees) == 2:
            this, base = (results[name][t.label] for t in trees)
            results[name]["ratio_this_over_base"] = {
                "sim_per_wall": ratio(this["sim_seconds_per_wall_second"], base["sim_seconds_per_wall_second"]),
                "cpu_per_cycle": {
                    node: ratio(this["cpu_us_per_cycle"][node], base["cpu_us_per_cycle"][node])
                    for node in this["cpu_us_per_cycle"]
                },
            }
    this = {name: results[name]["this"] for name in configurations}
    results["targets_this"] = {
        "realtime_1khz_missed_below_0.5pct": this["realtime_1khz"]["missed_fraction"] < 0.005,
        "realtime_1khz_p99_below_1ms": this["realtime_1khz"]["latency_p99_us_run"] < 1000.0,
        "lockstep_500hz_at_least_3x_realtime": this["lockstep_500hz"]["sim_seconds_per_wall_second"] >= 3.0,
    }
    save(results, args.output)


if __name__ == "__main__":
    main()
