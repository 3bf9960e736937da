#!/usr/bin/env python3
"""Benchmark of the whole graph: per-node CPU per control cycle, lockstep speed, realtime misses.

Configurations (each run until the operator ends the run; ``--only`` picks some):

- ``lockstep_separate`` / ``lockstep_composed``: the control graph (driver, trajectory
  generator, both controllers, operator) on experiment2_operator_short: simulated seconds per
  wall second and every process's CPU time per control cycle (CPU seconds / cycles).
- ``lockstep_vision`` / ``lockstep_vision_composed``: experiment2_short (realistic profile) with camera,
  vision and recorder, the control graph in separate processes / composed in one.
- ``realtime_500hz`` / ``realtime_500hz_composed``: the control graph in realtime at 500 Hz
  (config/realtime.yaml), separate / composed: missed-cycle fraction per stream, state-to-command
  latency p50 / p99 (the driver's histogram), overruns of the driver's own tick.
- ``realtime_500hz_vision``: experiment2_short with camera, vision and recorder in realtime at 500 Hz,
  separate processes; ``..._control_box``: the same with the driver and both controllers in one process.
- ``realtime_1khz_composed``: the control graph composed in realtime at 1 kHz.
- ``--curve``: missed cycles vs control rate (250, 500, 1000 Hz), separate and composed.

With ``--against REF`` every configuration is also run on a worktree of REF and the ratios are
printed (this / REF). Prints and saves JSON (default bench_results/bench_graph.json).

    python scripts/bench_graph.py [--against e5b57fa] [--only NAME ...] [--curve] [--calibration FILE]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchlib import GraphSpec, add_against_argument, calibrate, machine, ratio, run_graph, save, source_trees

from rcm_surgery.tools.control_graph import CONTROL_BOX  # the installed (this) checkout

VISION = {"experiment": "experiment2_short", "profile": "realistic", "vision": True, "recorder": True}
CONFIGURATIONS = {
    "lockstep_separate": GraphSpec(),
    "lockstep_composed": GraphSpec(composed=True),
    "lockstep_vision": GraphSpec(**VISION),
    "lockstep_vision_composed": GraphSpec(composed=True, **VISION),
    "realtime_500hz": GraphSpec(synchronization="realtime"),
    "realtime_500hz_composed": GraphSpec(synchronization="realtime", composed=True),
    "realtime_500hz_vision": GraphSpec(synchronization="realtime", **VISION),
    "realtime_500hz_vision_control_box": GraphSpec(synchronization="realtime", composed=CONTROL_BOX, **VISION),
    "realtime_1khz_composed": GraphSpec(synchronization="realtime", rate_hz=1000.0, composed=True),
}
CURVE_RATES = (250.0, 500.0, 1000.0)


def _worst_missed(result: dict) -> float | None:
    fractions = [
        result[s]["missed_fraction"] for s in ("task_torque", "nullspace_torque", "operator_wrench") if s in result
    ]
    return max(fractions) if fractions else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_against_argument(parser)
    parser.add_argument("--only", nargs="+", choices=sorted(CONFIGURATIONS), help="run only these configurations")
    parser.add_argument("--curve", action="store_true", help="also missed cycles vs control rate")
    parser.add_argument("--calibration", type=Path, help="calibration file for the vision configurations")
    parser.add_argument("--domain", type=int, default=160)
    parser.add_argument("--output", type=Path, default=Path("bench_results/bench_graph.json"))
    args = parser.parse_args()
    trees = source_trees(args.against)
    chosen = {name: CONFIGURATIONS[name] for name in (args.only or CONFIGURATIONS)}
    if args.curve:
        for composed in (False, True):
            for rate in CURVE_RATES:
                label = f"curve_{'composed' if composed else 'separate'}_{rate:.0f}hz"
                chosen[label] = GraphSpec(synchronization="realtime", rate_hz=rate, composed=composed)
    calibration = args.calibration
    if calibration is None and any(spec.vision for spec in chosen.values()):
        calibration = calibrate(trees[0], args.domain + 99)
    results: dict = {"benchmark": "graph", "machine": machine(), "trees": {t.label: t.commit for t in trees}}
    domain = args.domain
    for name, spec in chosen.items():
        entry = {}
        for tree in trees:
            domain += 1
            entry[tree.label] = run_graph(tree, spec, domain, calibration)
            print(name, tree.label, entry[tree.label], flush=True)
        if len(trees) == 2:
            this, base = entry[trees[0].label], entry[trees[1].label]
            entry["ratio_this_over_base"] = {
                "sim_per_wall": ratio(this.get("sim_per_wall"), base.get("sim_per_wall")),
                "cpu_per_cycle": {
                    node: ratio(this["cpu_us_per_cycle"].get(node), cpu)
                    for node, cpu in base.get("cpu_us_per_cycle", {}).items()
                    if "cpu_us_per_cycle" in this
                },
            }
        entry["worst_missed_fraction"] = {
            label: _worst_missed(entry[label]) for label in entry if label in results["trees"]
        }
        results[name] = entry
    save(results, args.output)


if __name__ == "__main__":
    main()
