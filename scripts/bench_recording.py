#!/usr/bin/env python3
"""Does recording slow the simulation? Experiment 2 (short), lockstep, separate processes,
with and without the recorder (and, when the camera node is installed, with the camera
rendering at 30 Hz and its images recorded). Target: recording slows the lockstep run by
at most 10 %. Prints and saves JSON (default bench_results/bench_recording.json).

    python scripts/bench_recording.py [--repeats N] [--output PATH]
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from graph_helpers import graph_commands, params  # noqa: E402
from ros_helpers import node_command, processes, ros_env  # noqa: E402


def run_once(domain: int, record: bool, camera: bool, work: Path) -> dict:
    commands = graph_commands("ideal", "experiment2_operator_short", composed=False)
    extra = []
    if camera:
        extra.append(node_command("camera", *params("camera")))
    bag = work / f"bag_{domain}_{time.monotonic_ns()}"
    if record:
        extra.append(node_command("recorder", *params("recorder"), "-p", f"output:={bag}", "-p", "image_rate_hz:=30.0"))
    logs = work / f"logs_{domain}_{record}_{camera}"
    logs.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with processes(extra + commands, ros_env(domain), logs) as procs:
        operator = procs[-1]
        operator.wait(timeout=900)
        wall = time.monotonic() - start
    result = {"record": record, "camera": camera, "wall_s": wall, "operator_exit": operator.returncode}
    if record and (bag / "metadata.yaml").exists():
        result["bag_mb"] = sum(f.stat().st_size for f in bag.glob("*")) / 1e6
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--output", type=Path, default=ROOT / "bench_results/bench_recording.json")
    parser.add_argument("--domain", type=int, default=190)
    args = parser.parse_args()
    camera = shutil.which("camera", path=str(Path(sys.executable).parent)) is not None
    work = Path(tempfile.mkdtemp(prefix="bench_recording_"))
    runs: dict[str, list[dict]] = {"without_recorder": [], "with_recorder": []}
    domain = args.domain
    for _ in range(args.repeats):
        for label, record in (("without_recorder", False), ("with_recorder", True)):
            runs[label].append(run_once(domain, record, camera, work))
            domain += 1
            print(label, runs[label][-1], flush=True)
    base = statistics.median(r["wall_s"] for r in runs["without_recorder"])
    recorded = statistics.median(r["wall_s"] for r in runs["with_recorder"])
    result = {
        "experiment": "experiment2_operator_short (16 s of sim time), lockstep 500 Hz, separate processes",
        "camera_rendering_30hz": camera,
        "runs": runs,
        "median_wall_s": {"without_recorder": base, "with_recorder": recorded},
        "slowdown_percent": 100.0 * (recorded - base) / base,
    }
    result["target_at_most_10_percent"] = result["slowdown_percent"] <= 10.0
    shutil.rmtree(work, ignore_errors=True)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=2))


if __name__ == "__main__":
    main()
