#!/usr/bin/env python3
"""Compare two recorded runs message by message: are they bit-identical?

For every per-cycle topic both bags hold (joint states, external torque, tool and desired poses,
torque commands, the operator's wrench, the swivel state), the messages are matched by header
stamp and their numbers compared exactly (the raw bytes may differ in CDR padding only). Prints
and saves JSON (default bench_results/compare_runs.json); exits 1 if any number differs.

    python scripts/compare_runs.py RUN_A/bag RUN_B/bag [--output PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from rcm_surgery.recording.reader import BagReader
from rcm_surgery.ros import cdr

DECODERS = {
    "sensor_msgs/msg/JointState": lambda d: np.concatenate(
        [(v := cdr.decode_joint_state(d)).position, v.velocity, v.effort]
    ),
    "geometry_msgs/msg/PoseStamped": lambda d: np.concatenate(
        [(v := cdr.decode_pose_stamped(d)).position, v.orientation]
    ),
    "geometry_msgs/msg/TwistStamped": lambda d: np.concatenate([(v := cdr.decode_twist_stamped(d)).linear, v.angular]),
    "geometry_msgs/msg/WrenchStamped": lambda d: np.concatenate([(v := cdr.decode_wrench_stamped(d)).force, v.torque]),
}
TOPICS = (
    "/lwr/joint_states",
    "/lwr/external_torque",
    "/lwr/tool_pose",
    "/lwr/desired_pose",
    "/lwr/desired_twist",
    "/lwr/command/task_torque",
    "/lwr/command/nullspace_torque",
    "/operator/wrench",
    "/swivel/state",
)


def series(bag: Path) -> dict[str, dict[int, np.ndarray]]:
    """topic -> stamp -> values (the first message of each stamp: a republished state is the same)."""
    reader = BagReader(bag)
    out: dict[str, dict[int, np.ndarray]] = {}
    for message in reader.messages([t for t in TOPICS if t in reader.topics]):
        decode = DECODERS.get(message.type)
        if decode is not None:
            out.setdefault(message.topic, {}).setdefault(cdr.stamp_ns(message.data), decode(message.data))
    return out


def compare(a: Path, b: Path) -> dict:
    first, second = series(a), series(b)
    topics = {}
    for topic in sorted(set(first) & set(second)):
        common = sorted(set(first[topic]) & set(second[topic]))
        difference = max(
            (float(np.max(np.abs(first[topic][s] - second[topic][s]))) for s in common if len(first[topic][s])),
            default=0.0,
        )
        identical = all(np.array_equal(first[topic][s], second[topic][s], equal_nan=True) for s in common)
        topics[topic] = {
            "common_stamps": len(common),
            "only_in_a": len(first[topic]) - len(common),
            "only_in_b": len(second[topic]) - len(common),
            "max_abs_difference": difference,
            "identical": identical,
        }
    return {"a": str(a), "b": str(b), "topics": topics, "identical": all(t["identical"] for t in topics.values())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--output", type=Path, default=Path("bench_results/compare_runs.json"))
    args = parser.parse_args()
    result = compare(args.a, args.b)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return 0 if result["identical"] and result["topics"] else 1


if __name__ == "__main__":
    sys.exit(main())
