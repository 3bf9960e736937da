#!/usr/bin/env python3
"""Benchmark of the ROS-free core: microseconds per control cycle.

(a) the impedance law (Eq. 9-10 with its kinematics), (b) the null-space controller
(Eq. 11-14 with the feasible swivel range), (c) the interpolator plus the orientation
update (Eq. 1-6 with the forward kinematics), along a smooth joint trajectory around the
Experiment 1 pose. Prints and saves JSON (default bench_results/bench_core.json).

    python scripts/bench_core.py [--cycles N] [--output PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rcm_surgery.core.impedance import CartesianImpedanceController
from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel_compliance import SwivelComplianceController
from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics
from rcm_surgery.core.trajectory import TrajectoryGenerator

K_X = [3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0]
D_X = [30.0, 30.0, 30.0, 3.5, 3.5, 3.5]


def _stats(samples: list[float]) -> dict:
    us = np.array(samples) * 1e6
    return {
        "mean_us": float(us.mean()),
        "p50_us": float(np.percentile(us, 50)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(us.max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=20000)
    parser.add_argument("--output", type=Path, default=Path("bench_results/bench_core.json"))
    args = parser.parse_args()

    model = RobotModel()
    tip = np.array([-0.46, 0.38, 0.11])
    rotation = pin.rpy.rpyToMatrix(-2.95, 0.03, 0.36)
    q0 = inverse_kinematics(model, tip, rotation, 0.0, ArmConfiguration(1, -1, 1))
    impedance = CartesianImpedanceController(model, K_X, D_X)
    swivel = SwivelComplianceController(model)
    trajectory = TrajectoryGenerator(model)
    state0 = model.compute(q0, dynamics=False)
    trajectory.register_trocar(state0)
    trajectory.track(state0, 0.0)
    circle = [
        tip + 0.06 * rotation[:, 2] + 0.015 * np.array([math.cos(a), math.sin(a), 0.0])
        for a in np.linspace(0.0, 2 * math.pi, 40)
    ]
    trajectory.set_path(np.array(circle), 0.0, state0)

    dt = 0.002
    rng = np.random.default_rng(0)
    amplitude = rng.uniform(0.02, 0.08, 7)
    frequency = rng.uniform(0.1, 0.5, 7)
    times = {"impedance": [], "nullspace": [], "trajectory": [], "total": []}
    clock = time.perf_counter
    for k in range(args.cycles):
        t = k * dt
        q = q0 + amplitude * np.sin(2 * math.pi * frequency * t)
        dq = amplitude * 2 * math.pi * frequency * np.cos(2 * math.pi * frequency * t)
        tau_ext = 0.1 * np.sin(t + np.arange(7))
        t0 = clock()
        state = model.compute(q, dq, dynamics=False)
        desired = trajectory.step(state, t)
        t1 = clock()
        impedance.step(q, dq, desired.position, desired.rotation)
        t2 = clock()
        swivel.step(q, dq, tau_ext)
        t3 = clock()
        times["trajectory"].append(t1 - t0)
        times["impedance"].append(t2 - t1)
        times["nullspace"].append(t3 - t2)
        times["total"].append(t3 - t0)
    warm = slice(200, None)  # skip import/first-call effects
    result = {
        "benchmark": "core per control cycle",
        "cycles": args.cycles,
        "machine": {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()},
        "a_impedance": _stats(times["impedance"][warm]),
        "b_nullspace_with_feasible_range": _stats(times["nullspace"][warm]),
        "c_interpolator_orientation": _stats(times["trajectory"][warm]),
        "a_plus_b_plus_c": _stats(times["total"][warm]),
        "target": {"mean_us": 150.0, "p99_us": 300.0},
    }
    total = result["a_plus_b_plus_c"]
    result["meets_target"] = total["mean_us"] < 150.0 and total["p99_us"] < 300.0
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
