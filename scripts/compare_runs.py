#!/usr/bin/env python3
"""Compare two recorded runs message by message: are they bit-identical?

For every per-cycle topic both bags hold (joint states, external torque, tool and desired poses,
torque commands, the operator's wrench, the swivel state), the messages are matched by header
stamp and their numbers compared exactly (the raw bytes may differ in CDR padding only). Prints
and saves JSON (default bench_results/compare_runs.json); exits 1 if any number differs.

Runs whose operative switch happened at different times (a result moved) compare better with
``--align operative``: B's stamps are shifted so both switches coincide and only messages from
the switch on are compared; each topic then also reports the median difference and, for poses,
the largest position difference.

    python scripts/compare_runs.py RUN_A/bag RUN_B/bag [--align operative] [--output PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from rcm_surgery.analysis.errors import AnalysisError
from rcm_surgery.analysis.load import load_recording
from rcm_surgery.analysis.metrics import first_event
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

Series = dict[str, dict[int, np.ndarray]]
POSE_TOPICS = ("/lwr/tool_pose", "/lwr/desired_pose")  # values start with the position (m)


def series(bag: Path) -> Series:
    """topic -> stamp -> values (the first message of each stamp: a republished state is the same)."""
    reader = BagReader(bag)
    out: Series = {}
    for message in reader.messages([t for t in TOPICS if t in reader.topics]):
        decode = DECODERS.get(message.type)
        if decode is not None:
            out.setdefault(message.topic, {}).setdefault(cdr.stamp_ns(message.data), decode(message.data))
    return out


def compare_series(first: Series, second: Series, shift_ns: int = 0, from_ns: int | None = None) -> dict:
    """Per topic: stamps in common (second's shifted by ``shift_ns``, from ``from_ns`` on) and differences."""
    topics = {}
    for topic in sorted(set(first) & set(second)):
        a = {s: v for s, v in first[topic].items() if from_ns is None or s >= from_ns}
        b = {s + shift_ns: v for s, v in second[topic].items() if from_ns is None or s + shift_ns >= from_ns}
        common = sorted(set(a) & set(b))
        per_message = np.array([float(np.max(np.abs(a[s] - b[s]))) if len(a[s]) else 0.0 for s in common])
        entry = {
            "common_stamps": len(common),
            "only_in_a": len(a) - len(common),
            "only_in_b": len(b) - len(common),
            "max_abs_difference": float(per_message.max(initial=0.0)),
            "median_abs_difference": float(np.median(per_message)) if len(common) else 0.0,
            "identical": all(np.array_equal(a[s], b[s], equal_nan=True) for s in common),
        }
        if topic in POSE_TOPICS:
            entry["max_position_difference_m"] = max(
                (float(np.linalg.norm(a[s][:3] - b[s][:3])) for s in common), default=0.0
            )
        topics[topic] = entry
    return {"topics": topics, "identical": all(t["identical"] for t in topics.values())}


def operative_ns(bag: Path) -> int:
    """Stamp of the run's operative switch (its mode event)."""
    try:
        stamp = first_event(load_recording(bag), "operative")
    except AnalysisError as error:
        raise SystemExit(f"compare_runs: no operative switch to align on: {error}") from None
    if stamp is None:
        raise SystemExit(f"compare_runs: no operative switch to align on in {bag}")
    return stamp


def compare(a: Path, b: Path, align: str | None = None) -> dict:
    shift_ns, from_ns = 0, None
    if align == "operative":
        from_ns = operative_ns(a)
        shift_ns = from_ns - operative_ns(b)
    result = compare_series(series(a), series(b), shift_ns, from_ns)
    return {"a": str(a), "b": str(b), "align": align, "shift_b_s": shift_ns / 1e9, **result}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--align", choices=["operative"], help="shift B so both operative switches coincide")
    parser.add_argument("--output", type=Path, default=Path("bench_results/compare_runs.json"))
    args = parser.parse_args()
    result = compare(args.a, args.b, args.align)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return 0 if result["identical"] and result["topics"] else 1


if __name__ == "__main__":
    sys.exit(main())
