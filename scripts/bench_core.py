#!/usr/bin/env python3
"""Benchmark of the ROS-free core: microseconds per control cycle.

(a) the impedance law (Eq. 9-10 with its kinematics), (b) the null-space controller
(Eq. 11-14 with the feasible swivel range), (c) the interpolator plus the orientation
update (Eq. 1-6, with the forward kinematics where the generator needs them), along a smooth
joint trajectory around the Experiment 1 pose, each called as its node calls it. With
``--against REF`` the same script also runs on a worktree of REF (benchlib; the calls a
version does not know, such as validate=False, are left out for it) and the ratios are
printed. Prints and saves JSON (default bench_results/bench_core.json).

    python scripts/bench_core.py [--cycles N] [--against REF] [--output PATH]
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import subprocess
import sys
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


def _accepts(function, name: str) -> bool:
    return name in inspect.signature(function).parameters


def measure(cycles: int) -> dict:
    """Microseconds per cycle of the three parts, as the nodes of the imported version call them."""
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

    fast = _accepts(swivel.step, "validate")  # this version validates once, at the node's boundary
    swivel_kwargs = {"validate": False} if fast else {}
    impedance_kwargs = {"validate": False} if fast else {}
    lazy_state = hasattr(trajectory, "uses_state")
    dt = 0.002
    rng = np.random.default_rng(0)
    amplitude = rng.uniform(0.02, 0.08, 7)
    frequency = rng.uniform(0.1, 0.5, 7)
    times = {"impedance": [], "nullspace": [], "trajectory": [], "total": []}
    clock = time.perf_counter
    for k in range(cycles):
        t = k * dt
        q = q0 + amplitude * np.sin(2 * math.pi * frequency * t)
        dq = amplitude * 2 * math.pi * frequency * np.cos(2 * math.pi * frequency * t)
        tau_ext = 0.1 * np.sin(t + np.arange(7))
        t0 = clock()
        if lazy_state and not trajectory.uses_state():
            desired = trajectory.step(None, t)
        else:
            desired = trajectory.step(model.compute(q, dq, dynamics=False), t)
        t1 = clock()
        impedance.step(q, dq, desired.position, desired.rotation, **impedance_kwargs)
        t2 = clock()
        if fast:
            swivel.step(q, dq, tau_ext, t, **swivel_kwargs)
        else:
            swivel.step(q, dq, tau_ext)
        t3 = clock()
        times["trajectory"].append(t1 - t0)
        times["impedance"].append(t2 - t1)
        times["nullspace"].append(t3 - t2)
        times["total"].append(t3 - t0)
    warm = slice(200, None)  # skip import/first-call effects
    return {
        "a_impedance": _stats(times["impedance"][warm]),
        "b_nullspace_with_feasible_range": _stats(times["nullspace"][warm]),
        "c_interpolator_orientation": _stats(times["trajectory"][warm]),
        "a_plus_b_plus_c": _stats(times["total"][warm]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=20000)
    parser.add_argument("--output", type=Path, default=Path("bench_results/bench_core.json"))
    parser.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)  # one tree, JSON on stdout
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from benchlib import add_against_argument, machine, ratio, save, source_trees

    add_against_argument(parser)
    args = parser.parse_args()
    if args.inner:
        print(json.dumps(measure(args.cycles)))
        return
    trees = source_trees(args.against)
    result: dict = {"benchmark": "core per control cycle", "cycles": args.cycles, "machine": machine()}
    result["trees"] = {t.label: t.commit for t in trees}
    for tree in trees:  # each in its own interpreter, on its own sources
        command = [sys.executable, __file__, "--inner", "--cycles", str(args.cycles)]
        out = subprocess.run(command, env=tree.env(), check=True, capture_output=True, text=True).stdout
        result[tree.label] = json.loads(out.strip().splitlines()[-1])
    if len(trees) == 2:
        this, base = (result[t.label] for t in trees)
        result["ratio_this_over_base"] = {part: ratio(this[part]["mean_us"], base[part]["mean_us"]) for part in this}
    total = result["this"]["a_plus_b_plus_c"]
    result["target"] = {"mean_us": 150.0, "p99_us": 300.0}
    result["meets_target"] = total["mean_us"] < 150.0 and total["p99_us"] < 300.0
    save(result, args.output)


if __name__ == "__main__":
    main()
