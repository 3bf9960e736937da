#!/usr/bin/env python3
"""Does recording slow the simulation? Experiment 2 (short, operator-fed path), lockstep,
separate processes, with and without the recorder. With --camera the camera renders at 30 Hz
of sim time in both cases (the vision node subscribes to the images) and the recorder also
records the images at --image-rate. Target: recording slows the lockstep run by at most
10 %. Prints and saves JSON (default bench_results/bench_recording[_camera].json).

    python scripts/bench_recording.py [--camera [--no-images]] [--image-rate HZ] [--repeats N] [--output PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from graph_helpers import graph_commands, params  # noqa: E402
from ros_helpers import node_command, processes, ros_env  # noqa: E402


def run_once(domain: int, record: bool, camera: bool, work: Path, image_rate: float, images: bool = True) -> dict:
    commands = graph_commands("ideal", "experiment2_operator_short", composed=False)
    extra = []
    if camera:  # rendering in both cases: the vision node (no calibration) subscribes to the images
        extra += [node_command("camera", *params("camera")), node_command("vision", *params("vision"))]
    bag = work / f"bag_{domain}_{time.monotonic_ns()}"
    if record:
        recorder_args = ["-p", f"output:={bag}", "-p", f"image_rate_hz:={image_rate}"]
        if not images:
            recorder_args += ["-p", "exclude_topics:=[/parameter_events,/camera/image_raw]"]
        extra.append(node_command("recorder", *params("recorder"), *recorder_args))
    logs = work / f"logs_{domain}_{record}_{camera}"
    logs.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with processes(extra + commands, ros_env(domain), logs) as procs:
        handles = [psutil.Process(p.pid) for p in procs[:-1]]
        operator = procs[-1]
        operator.wait(timeout=900)
        wall = time.monotonic() - start
        cpu_s = {}
        for command, handle in zip(extra + commands, handles, strict=False):
            times = handle.cpu_times()
            cpu_s[Path(command[0]).name] = round(times.user + times.system, 2)
    result = {"record": record, "camera": camera, "wall_s": wall, "operator_exit": operator.returncode, "cpu_s": cpu_s}
    if record and (bag / "metadata.yaml").exists():
        result["bag_mb"] = sum(f.stat().st_size for f in bag.glob("*")) / 1e6
        result.update(state_continuity(bag))
    return result


def state_continuity(bag: Path) -> dict:
    """Lost cycles: gaps between consecutive /lwr/joint_states stamps in the bag (read with rosbags)."""
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        connections = [c for c in reader.connections if c.topic == "/lwr/joint_states"]
        headers = [reader.deserialize(raw, c.msgtype).header for c, _, raw in reader.messages(connections=connections)]
    stamps = [h.stamp.sec * 10**9 + h.stamp.nanosec for h in headers]
    steps = np.diff(np.unique(stamps))
    period = int(np.median(steps)) if len(steps) else 0
    lost = int(np.sum(steps // period - 1)) if period else 0
    return {"joint_states_recorded": len(stamps), "joint_states_lost_between_first_and_last": lost}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--camera", action="store_true", help="camera and vision running, images recorded")
    parser.add_argument("--image-rate", type=float, default=30.0, help="recorded images per sim second")
    parser.add_argument("--no-images", action="store_true", help="with --camera: record everything but the images")
    parser.add_argument("--output", type=Path, default=None)
    parser.add_argument("--domain", type=int, default=190)
    args = parser.parse_args()
    camera = args.camera
    suffix = ("_camera" if camera else "") + ("_no_images" if camera and args.no_images else "")
    output = args.output or ROOT / f"bench_results/bench_recording{suffix}.json"
    work = Path(tempfile.mkdtemp(prefix="bench_recording_"))
    runs: dict[str, list[dict]] = {"without_recorder": [], "with_recorder": []}
    domain = args.domain
    for _ in range(args.repeats):
        for label, record in (("without_recorder", False), ("with_recorder", True)):
            runs[label].append(run_once(domain, record, camera, work, args.image_rate, not args.no_images))
            domain += 1
            print(label, runs[label][-1], flush=True)
    base = statistics.median(r["wall_s"] for r in runs["without_recorder"])
    recorded = statistics.median(r["wall_s"] for r in runs["with_recorder"])
    result = {
        "experiment": "experiment2_operator_short (16 s of sim time), lockstep 500 Hz, separate processes",
        "camera_rendering_30hz": camera,
        "recorded_image_rate_hz": args.image_rate if camera and not args.no_images else None,
        "runs": runs,
        "median_wall_s": {"without_recorder": base, "with_recorder": recorded},
        "slowdown_percent": 100.0 * (recorded - base) / base,
    }
    result["target_at_most_10_percent"] = result["slowdown_percent"] <= 10.0
    shutil.rmtree(work, ignore_errors=True)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=2))


if __name__ == "__main__":
    main()
