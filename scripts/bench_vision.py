#!/usr/bin/env python3
"""Benchmark of the camera and vision nodes while the control graph runs.

(1) In this process, ROS-free: render ms per 1280x720 frame (MuJoCo, EGL), board detection and
pose ms per frame (cv2.aruco + solvePnP), at the robot's start pose and with the arm over the
board. (2) Processes over DDS: robot_driver in lockstep at 500 Hz with minimal_controller
answering task and null-space torques (lockstep_inputs [task_torque, nullspace_torque]) as the
control graph, first alone, then with camera (30 Hz of sim time) and vision (feedback image
subscribed by this process, like a user watching it): CPU share of every process, simulated
seconds per wall second, frames rendered / skipped, detection ms in the nodes. Uses a
calibration file (--calibration) or runs the calibrator first. Prints and saves JSON (default
bench_results/bench_vision.json).

    python scripts/bench_vision.py [--seconds S] [--calibration PATH] [--output PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MUJOCO_GL", "egl")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402

from ros_helpers import Probe, node_command, processes, ros_env  # noqa: E402


def config(name: str) -> str:
    return str(ROOT / "config" / f"{name}.yaml")


def offline(frames: int) -> dict:
    """Render and detection cost in this process (no ROS)."""
    import pinocchio as pin

    from rcm_surgery.core.robot_model import RobotModel
    from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics
    from rcm_surgery.scenario.board import BoardSpec
    from rcm_surgery.sim.camera import SceneRenderer
    from rcm_surgery.sim.world import build_world
    from rcm_surgery.vision.calibration import invert, transform_difference
    from rcm_surgery.vision.detection import BoardDetector

    world, model = build_world("ideal"), RobotModel()
    renderer = SceneRenderer(world)
    detector = BoardDetector(BoardSpec(), renderer.camera.matrix)
    start = inverse_kinematics(
        model,
        np.array([-0.4502, 0.3633, 0.2081]),
        pin.rpy.rpyToMatrix(3.0529, -0.1727, 2.5618),
        0.0,
        ArmConfiguration(1, -1, 1),
    )
    over_board = inverse_kinematics(
        model, np.array([-0.55, -0.08, -0.04]), np.diag([1.0, -1.0, -1.0]), 0.5, ArmConfiguration(1, -1, 1)
    )
    results = {}
    for name, q in (("start_pose", start), ("arm_over_board", over_board)):
        renderer.render(q)  # warm-up
        wall, cpu, detect, pose, errors, markers = [], [], [], [], [], []
        for k in range(frames):
            qk = q + 0.01 * np.sin(0.3 * k + np.arange(7))
            w0, c0 = time.perf_counter(), time.process_time()
            image = renderer.render(qk)
            wall.append(time.perf_counter() - w0)
            cpu.append(time.process_time() - c0)
            detection = detector.detect(image)
            detect.append(detection.detect_time)
            pose.append(detection.pose_time)
            markers.append(detection.markers)
            if detection.camera_board is not None:
                truth = invert(renderer.optical_pose()) @ world.scene.board_pose
                errors.append(transform_difference(detection.camera_board, truth)[0])
        results[name] = {
            "render_ms_per_frame": {
                "median": 1e3 * float(np.median(wall)),
                "p95": 1e3 * float(np.percentile(wall, 95)),
            },
            "render_cpu_ms_per_frame": 1e3 * float(np.median(cpu)),
            "detection_ms_per_frame": {
                "median": 1e3 * float(np.median(detect)),
                "p95": 1e3 * float(np.percentile(detect, 95)),
            },
            "pose_ms_per_frame": {"median": 1e3 * float(np.median(pose)), "p95": 1e3 * float(np.percentile(pose, 95))},
            "markers_median": float(np.median(markers)),
            "board_position_error_mm": {"median": 1e3 * float(np.median(errors)), "max": 1e3 * float(np.max(errors))}
            if errors
            else None,
        }
    renderer.close()
    return results


def calibrate(domain: int, output: Path) -> float:
    """The calibration procedure (driver + camera + calibrator); returns its wall time."""
    commands = [
        node_command(
            "robot_driver", "--params-file", config("robot_driver"), "-p", "lockstep_inputs:=[operator_wrench]"
        ),
        node_command("camera", "--params-file", config("camera")),
        node_command("calibrator", "--params-file", config("calibrator"), "-p", f"output:={output}"),
    ]
    start = time.monotonic()
    with tempfile.TemporaryDirectory() as logs, processes(commands, ros_env(domain), Path(logs)) as procs:
        if procs[2].wait(timeout=300) != 0:
            raise SystemExit("bench_vision: the calibration failed; see the calibrator's log")
    return time.monotonic() - start


def _values(array: DiagnosticArray, name: str) -> dict[str, str] | None:
    for status in array.status:
        if status.name == name:
            return {kv.key: kv.value for kv in status.values}
    return None


def graph(domain: int, seconds: float, calibration: Path | None, feedback: bool) -> dict:
    """The control graph (driver lockstep + minimal_controller), optionally with camera + vision."""
    probe = Probe(domain, "bench_vision_probe")
    latest: dict[str, dict] = {}
    detect_ms: list[float] = []
    pose_ms: list[float] = []

    def on_diagnostics(array: DiagnosticArray) -> None:
        for name in ("robot_driver: robot", "camera: render", "vision: board"):
            values = _values(array, name)
            if values is not None:
                latest[name] = values
                if name == "vision: board" and "detect_ms" in values:
                    detect_ms.append(float(values["detect_ms"]))
                    pose_ms.append(float(values["pose_ms"]))

    probe.record(DiagnosticArray, "/diagnostics", 50, keep=False, callback=on_diagnostics)
    images = [0]
    if calibration is not None and feedback:
        probe.record(Image, "/vision/feedback", 1, keep=False, callback=lambda _: images.__setitem__(0, images[0] + 1))
    commands = [
        node_command(
            "robot_driver",
            "--params-file",
            config("robot_driver"),
            "-p",
            "lockstep_inputs:=[task_torque, nullspace_torque]",
            "-p",
            "diagnostics_period:=0.5",
        ),
        node_command("minimal_controller"),
    ]
    names = ["robot_driver", "minimal_controller"]
    if calibration is not None:
        commands += [
            node_command("camera", "--params-file", config("camera")),
            node_command("vision", "--params-file", config("vision"), "-p", f"calibration:={calibration}"),
        ]
        names += ["camera", "vision"]
    with tempfile.TemporaryDirectory() as logs, processes(commands, ros_env(domain), Path(logs)) as procs:
        wanted = ["robot_driver: robot"] + (["camera: render", "vision: board"] if calibration else [])
        probe.spin_until(lambda: all(w in latest for w in wanted), 90, "the graph")
        probe.spin(3.0)  # warm-up
        handles = [psutil.Process(p.pid) for p in procs]
        for handle in handles:
            handle.cpu_percent(None)
        wall0, sim0 = time.monotonic(), float(latest["robot_driver: robot"]["sim_time"])
        camera0 = dict(latest.get("camera: render", {}))
        n_detect, images0 = len(detect_ms), images[0]
        probe.spin(seconds)
        cpu = [handle.cpu_percent(None) for handle in handles]
        wall = time.monotonic() - wall0
        sim = float(latest["robot_driver: robot"]["sim_time"]) - sim0
        camera1 = dict(latest.get("camera: render", {}))
        alive = [p.poll() is None for p in procs]
    probe.close()
    result = {
        "wall_s": wall,
        "sim_seconds_per_wall_second": sim / wall,
        "cpu_percent_of_one_core": dict(zip(names, cpu, strict=True)),
        "all_processes_alive": all(alive),
    }
    if calibration is not None:
        frames = int(camera1["frames"]) - int(camera0["frames"])
        skipped = int(camera1["skipped_frames"]) - int(camera0["skipped_frames"])
        result.update(
            {
                "camera_frames_rendered": frames,
                "camera_frames_skipped": skipped,
                "camera_frames_per_sim_second": frames / max(sim, 1e-9),
                "camera_render_ms_mean_in_node": float(camera1["render_ms_mean"]),
                "camera_publish_ms_mean_in_node": float(camera1["publish_ms_mean"]),
                "vision_images_processed": len(detect_ms) - n_detect,
                "vision_detection_ms_median_in_node": float(np.median(detect_ms[n_detect:])),
                "vision_pose_ms_median_in_node": float(np.median(pose_ms[n_detect:])),
                "feedback_images_received": images[0] - images0,
                "camera_plus_vision_cpu_percent": cpu[2] + cpu[3],
            }
        )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="wall seconds measured per graph run")
    parser.add_argument("--frames", type=int, default=60, help="frames of the offline measurement")
    parser.add_argument("--calibration", type=Path, help="calibration file (default: run the calibrator first)")
    parser.add_argument("--no-feedback", action="store_true", help="do not subscribe to /vision/feedback")
    parser.add_argument("--output", type=Path, default=ROOT / "bench_results/bench_vision.json")
    parser.add_argument("--domain", type=int, default=180)
    args = parser.parse_args()
    results: dict = {"offline": offline(args.frames)}
    print(json.dumps(results, indent=2), flush=True)
    calibration = args.calibration
    if calibration is None:
        calibration = args.output.parent / "bench_vision_calibration.yaml"
        calibration.parent.mkdir(parents=True, exist_ok=True)
        results["calibration_run_wall_s"] = calibrate(args.domain, calibration)
    results["control_graph_alone"] = graph(args.domain + 1, args.seconds, None, False)
    results["control_graph_with_camera_and_vision"] = graph(
        args.domain + 2, args.seconds, calibration, not args.no_feedback
    )
    alone = results["control_graph_alone"]["sim_seconds_per_wall_second"]
    together = results["control_graph_with_camera_and_vision"]["sim_seconds_per_wall_second"]
    results["control_graph_slowdown_by_cpu_sharing"] = 1.0 - together / alone
    results["machine"] = {
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "gl_renderer": _gl_renderer(),
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))


def _gl_renderer() -> str:
    code = (
        "from mujoco.egl import GLContext; c = GLContext(16, 16); c.make_current(); "
        "from OpenGL import GL; print(GL.glGetString(GL.GL_RENDERER).decode())"
    )
    try:
        out = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "MUJOCO_GL": "egl"},
        )
        return out.stdout.strip() or out.stderr.strip()[-200:]
    except (OSError, subprocess.SubprocessError) as exc:
        return f"unknown ({exc})"


if __name__ == "__main__":
    main()
