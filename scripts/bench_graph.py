#!/usr/bin/env python3
"""Benchmark of the full control graph (driver, trajectory generator, impedance and null-space
controllers, operator) running Experiment 2 (short): realtime at 500 Hz and 1 kHz, separate
processes and composed in one process, plus the lockstep sim-time factor.

Per configuration: p50/p99 state-to-command latency over the run (driver's histogram, 10 us
bins), missed-cycle fraction of each command stream, CPU per process. Targets: 500 Hz
separate < 0.5 % missed; 1 kHz composed < 0.5 % missed. Prints and saves JSON (default
bench_results/bench_graph.json).

    python scripts/bench_graph.py [--output PATH]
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

from graph_helpers import graph_commands  # noqa: E402
from ros_helpers import Probe, processes, ros_env  # noqa: E402

STREAMS = ("task_torque", "nullspace_torque", "operator_wrench")


def _statuses(array: DiagnosticArray) -> dict[str, dict[str, str]]:
    return {s.name.removeprefix("robot_driver: "): {kv.key: kv.value for kv in s.values} for s in array.status}


def run(domain: int, synchronization: str, rate: float, composed: bool, experiment: str) -> dict:
    probe = Probe(domain, "bench_graph_probe")
    diagnostics = probe.record(DiagnosticArray, "/diagnostics")
    commands = graph_commands("ideal", experiment, composed)
    driver_args = [
        "-p",
        f"robot_driver:synchronization:={synchronization}",
        "-p",
        f"robot_driver:control_rate:={rate}",
        "-p",
        "robot_driver:diagnostics_period:=0.5",
    ]
    if synchronization == "realtime":  # the controllers answer each state with their latest other inputs
        driver_args += [
            "-p",
            "impedance_controller:input_synchronization:=latest",
            "-p",
            "nullspace_controller:input_synchronization:=latest",
        ]
    commands = [command + driver_args for command in commands]
    env = ros_env(domain)
    log_dir = Path(tempfile.mkdtemp(prefix="bench_graph_"))
    with processes(commands, env, log_dir) as procs:
        handles = [psutil.Process(p.pid) for p in procs]
        for handle in handles:
            handle.cpu_percent(None)
        operator = procs[0] if composed else procs[-1]
        start = time.monotonic()
        cpu = [0.0] * len(procs)
        while operator.poll() is None and time.monotonic() - start < 600:
            probe.spin(1.0)
            cpu = [h.cpu_percent(None) for h in handles]  # the last second before the end
        wall = time.monotonic() - start
    probe.close()
    status = _statuses(diagnostics[-1])
    names = ["control_graph"] if composed else [Path(c[0]).name for c in commands]
    result = {
        "synchronization": synchronization,
        "control_rate_hz": rate,
        "composed": composed,
        "operator_exit_code": operator.returncode,
        "wall_s": wall,
        "sim_s": float(status["robot"]["sim_time"]),
        "mode_at_end": status["robot"]["mode"],
        "watchdog_trips": int(status["robot"]["watchdog_trips"]),
        "cpu_percent_last_second": dict(zip(names, cpu, strict=True)),
    }
    result["sim_seconds_per_wall_second"] = result["sim_s"] / wall
    for stream in STREAMS:
        s = status.get(stream)
        if s is not None:
            cycles = int(s["cycles"])
            result[stream] = {
                "cycles": cycles,
                "missed_fraction": int(s["missed_cycles"]) / max(cycles, 1),
                "latency_p50_us": float(s["run_latency_p50_us"]),
                "latency_p99_us": float(s["run_latency_p99_us"]),
            }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=ROOT / "bench_results/bench_graph.json")
    parser.add_argument("--experiment", default="experiment2_operator_short")
    parser.add_argument("--domain", type=int, default=180)
    args = parser.parse_args()
    configurations = {
        "realtime_500hz_separate": ("realtime", 500.0, False),
        "realtime_500hz_composed": ("realtime", 500.0, True),
        "realtime_1khz_separate": ("realtime", 1000.0, False),
        "realtime_1khz_composed": ("realtime", 1000.0, True),
        "lockstep_500hz_separate": ("lockstep", 500.0, False),
        "lockstep_500hz_composed": ("lockstep", 500.0, True),
    }
    results = {}
    for index, (label, (sync, rate, composed)) in enumerate(configurations.items()):
        results[label] = run(args.domain + index, sync, rate, composed, args.experiment)
        print(label, json.dumps(results[label]), flush=True)

    def worst_missed(label: str) -> float:
        return max(results[label][s]["missed_fraction"] for s in STREAMS if s in results[label])

    results["targets"] = {
        "500hz_separate_missed_below_0.5pct": worst_missed("realtime_500hz_separate") < 0.005,
        "1khz_composed_missed_below_0.5pct": worst_missed("realtime_1khz_composed") < 0.005,
    }
    results["machine"] = {"cpus": os.cpu_count(), "python": sys.version.split()[0]}
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2))
    print(json.dumps(results["targets"], indent=2))


if __name__ == "__main__":
    main()
