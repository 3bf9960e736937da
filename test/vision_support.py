"""Shared by test_calibration.py and test_vision.py: one real calibration run per pytest session.

The calibration run is the product's procedure (robot_driver in manual lockstep mode answered
by the calibrator, the camera rendering): driver + camera + calibrator as processes over DDS.
It takes ~30 s, so its result (the calibration file) is computed once and shared.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ros_helpers import ROOT, SPEED_FACTOR, new_domain, node_command, processes, ros_env


@dataclass
class CalibrationRun:
    output: Path
    returncode: int | None
    log: str
    wall_seconds: float


_RESULT: list[CalibrationRun] = []


def config(name: str) -> str:
    return str(ROOT / "config" / f"{name}.yaml")


def calibration_run(tmp_path_factory) -> CalibrationRun:
    """Run the calibration procedure once per session (driver + camera + calibrator)."""
    if _RESULT:
        return _RESULT[0]
    folder = tmp_path_factory.mktemp("calibration")
    output = folder / "calibration.yaml"
    domain = new_domain()
    commands = [
        node_command(
            "robot_driver", "--params-file", config("robot_driver"), "-p", "lockstep_inputs:=[operator_wrench]"
        ),
        node_command("camera", "--params-file", config("camera")),
        node_command(
            "calibrator", "--params-file", config("calibrator"), "-p", f"output:={output}", "-p", "timeout:=150.0"
        ),
    ]
    start = time.monotonic()
    returncode = None
    with processes(commands, ros_env(domain), folder) as procs:
        try:
            returncode = procs[2].wait(timeout=170 * SPEED_FACTOR)
        except Exception:
            returncode = None
    log = "\n".join(p.read_text() for p in sorted(folder.glob("proc*.log")))
    _RESULT.append(CalibrationRun(output, returncode, log, time.monotonic() - start))
    return _RESULT[0]
