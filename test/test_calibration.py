"""Calibration: Kabsch registration (ROS-free), the touching hand on the simulated robot, and the
calibrator procedure as real processes (driver in manual lockstep mode + camera + calibrator)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from rcm_surgery.sim.human import TouchSequence, TouchSettings
from rcm_surgery.vision.calibration import (
    Calibration,
    board_corners,
    camera_in_base,
    invert,
    load_calibration,
    rigid_registration,
    transform_difference,
)
from ros_helpers import SPEED_FACTOR
from vision_support import calibration_run


def _random_transform(rng: np.random.Generator) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3] = pin.exp3(rng.uniform(-math.pi, math.pi, 3) / math.sqrt(3.0))
    transform[:3, 3] = rng.uniform(-1.0, 1.0, 3)
    return transform


def test_kabsch_recovers_known_transforms_exactly():
    rng = np.random.default_rng(1)
    for _ in range(20):
        truth = _random_transform(rng)
        points = rng.uniform(-0.2, 0.2, (rng.integers(3, 10), 3))
        estimate, residuals = rigid_registration(points, points @ truth[:3, :3].T + truth[:3, 3])
        assert np.abs(estimate - truth).max() < 1e-12
        assert residuals.max() < 1e-12


def test_kabsch_with_noise_is_close_and_reports_the_noise():
    rng = np.random.default_rng(2)
    sigma = 0.2e-3
    errors, rms = [], []
    for _ in range(200):
        truth = _random_transform(rng)
        points = board_corners((0.174, 0.246))
        target = points @ truth[:3, :3].T + truth[:3, 3] + rng.normal(0.0, sigma, (4, 3))
        estimate, residuals = rigid_registration(points, target)
        distance, angle = transform_difference(estimate, truth)
        errors.append((distance, angle))
        rms.append(np.sqrt(np.mean(residuals**2)))
        assert np.linalg.det(estimate[:3, :3]) == pytest.approx(1.0)
    errors = np.array(errors)
    assert np.median(errors[:, 0]) < 2 * sigma
    assert np.median(errors[:, 1]) < 4 * sigma / 0.15  # lever arm ~ the board's half diagonal
    # 4 points, 6 unknowns: E[residual^2] = sigma^2 (3n - 6) / n
    assert np.sqrt(np.mean(np.square(rms))) == pytest.approx(sigma * math.sqrt(6.0 / 4.0), rel=0.15)


def test_kabsch_never_returns_a_reflection_and_rejects_bad_input():
    points = board_corners((0.174, 0.246)) + [0.0, 0.0, 0.01] * np.array([[0], [1], [0], [1]])
    mirrored = points * [1.0, 1.0, -1.0]  # a reflection fits exactly; a rotation does not
    estimate, residuals = rigid_registration(points, mirrored)
    assert np.linalg.det(estimate[:3, :3]) == pytest.approx(1.0)
    assert residuals.max() > 1e-3
    with pytest.raises(ValueError, match="at least 3"):
        rigid_registration(points[:2], points[:2])
    with pytest.raises(ValueError, match="collinear"):
        line = np.outer(np.arange(4.0), [1.0, 2.0, 3.0])
        rigid_registration(line, line)
    with pytest.raises(ValueError, match="NaN"):
        rigid_registration(np.full((3, 3), np.nan), np.zeros((3, 3)))


def test_calibration_file_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    base_board, camera_board = _random_transform(rng), _random_transform(rng)
    points = board_corners((0.174, 0.246))
    touched = points @ base_board[:3, :3].T + base_board[:3, 3]
    calibration = Calibration(
        base_board=base_board,
        base_camera=camera_in_base(base_board, camera_board),
        camera_board=camera_board,
        board_points=points,
        touched_points=touched,
        residuals=np.array([1e-5, 2e-5, 3e-5, 4e-5]),
        camera_matrix=np.array([[869.0, 0.0, 639.5], [0.0, 869.0, 359.5], [0.0, 0.0, 1.0]]),
        image_size=(1280, 720),
    )
    loaded = load_calibration(calibration.save(tmp_path / "run" / "calibration.yaml"))
    assert np.allclose(loaded.base_camera @ loaded.camera_board, base_board, atol=1e-12)
    assert loaded.residual_max == pytest.approx(4e-5)
    assert np.allclose(loaded.touched_points, touched)
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: something else\n")
    with pytest.raises(ValueError, match="not a calibration file"):
        load_calibration(bad)


def test_touch_sequence_on_the_simulated_robot():
    """The hand touches the board corners on the MuJoCo plant; FK points register onto the truth."""
    from rcm_surgery.core.robot_model import RobotModel
    from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics
    from rcm_surgery.core.task_paths import to_frame
    from rcm_surgery.scenario.experiment import HandGuiding
    from rcm_surgery.sim.lwr import AppliedWrench, SimulatedLWR
    from rcm_surgery.sim.world import build_world

    world, model = build_world("ideal"), RobotModel()
    robot = SimulatedLWR(world, model)
    start = np.array([-0.4502, 0.3633, 0.2081])
    robot.reset(
        inverse_kinematics(model, start, pin.rpy.rpyToMatrix(-2.95, 0.03, 0.36), 0.0, ArmConfiguration(1, -1, 1))
    )
    points = board_corners(world.scene.board.size)
    settings = TouchSettings(
        tolerance=1e-4,
        speed_tolerance=5e-4,
        settle_time=0.2,
        hand=HandGuiding(stiffness=300.0, integral=600.0, damping=30.0, max_force=10.0),
    )
    sequence = TouchSequence(to_frame(points, world.scene.board_pose), settings, 0.002)
    estimate, t, tilt = robot.external_torque_estimate(), 0.0, 0.0
    while not (sequence.done or sequence.failed) and t < 60.0:
        m = robot.measure(estimate)
        state = model.compute(m.q, m.dq, dynamics=False)
        twist = state.tip_twist
        step = sequence.step(t, state.tip_position, twist[:3], state.tool_axis, twist[3:])
        if sequence.phase == "record":  # the tool is vertical where the points are touched
            tilt = max(tilt, math.degrees(math.acos(min(1.0, -state.tool_axis[2]))))
        rotation = state.tip_rotation
        tau, _ = robot.control("manual", np.zeros(7), np.zeros(7), estimate)
        robot.step(tau, [AppliedWrench("tool_tip", rotation.T @ step.force, rotation.T @ step.torque)], 0.002)
        estimate, t = robot.external_torque_estimate(), t + 0.002
    assert sequence.done, sequence.failure
    assert tilt < 2.0, f"tool tilted {tilt:.1f} deg from the vertical on a point"
    base_board, residuals = rigid_registration(points, np.array(sequence.touched))
    distance, angle = transform_difference(base_board, world.scene.board_pose)
    assert residuals.max() < 0.2e-3
    assert distance < 0.3e-3 and angle < math.radians(0.05)


def test_touch_sequence_times_out_on_an_unreachable_point():
    sequence = TouchSequence(np.array([[0.0, 0.0, 5.0]]), TouchSettings(point_timeout=1.0), 0.002)
    tip = np.zeros(3)
    events = [
        sequence.step(k * 0.002, tip, np.zeros(3), np.array([0.0, 0.0, -1.0]), np.zeros(3)).event for k in range(600)
    ]
    assert sequence.failed and "failed" in events
    assert "not touched within 1.0 s" in sequence.failure


# -- the calibrator procedure, real processes -----------------------------------------------------------
def test_calibrator_procedure(tmp_path_factory):
    from rcm_surgery.sim.camera import optical_pose
    from rcm_surgery.sim.world import build_world

    run = calibration_run(tmp_path_factory)
    assert run.returncode == 0, f"calibrator failed:\n{run.log[-4000:]}"
    calibration = load_calibration(run.output)
    print(
        f"calibration run {run.wall_seconds:.1f} s wall: residual RMS {calibration.residual_rms * 1e3:.4f} mm, "
        f"max {calibration.residual_max * 1e3:.4f} mm"
    )
    assert len(calibration.touched_points) == 4
    assert calibration.residual_max < 1e-3, "registration residual (mm) above 1 mm"
    assert "registration residual RMS" in run.log
    # Against the simulator's truth (the test may read it; the calibrator never does for the result).
    world = build_world("ideal")
    distance, angle = transform_difference(calibration.base_board, world.scene.board_pose)
    assert distance < 0.5e-3 and angle < math.radians(0.1), (distance, math.degrees(angle))
    distance, angle = transform_difference(calibration.base_camera, optical_pose(world))
    assert distance < 5e-3 and angle < math.radians(0.5), (distance, math.degrees(angle))
    assert np.allclose(calibration.base_camera @ calibration.camera_board, calibration.base_board, atol=1e-9)
    assert np.allclose(invert(invert(calibration.base_camera)), calibration.base_camera)


@pytest.mark.parametrize(
    ("camera_args", "calibrator_args", "expected"),
    [
        (["occluder:=full"], ["detection_timeout:=1.0"], "no board detection within 1.0 s: no markers"),
        (
            [],
            ["touch_points:=[1.5, 0.0, 0.0, 1.6, 0.0, 0.0, 1.5, 0.1, 0.0]"],
            "is not reachable with the tool vertical",
        ),
    ],
    ids=["board hidden", "unreachable point"],
)
def test_calibrator_fails_with_a_clear_reason(tmp_path, camera_args, calibrator_args, expected):
    from ros_helpers import new_domain, node_command, processes, ros_env
    from vision_support import config

    def params(args: list[str]) -> list[str]:
        return [item for arg in args for item in ("-p", arg)]

    output = tmp_path / "calibration.yaml"
    commands = [
        node_command(
            "robot_driver", "--params-file", config("robot_driver"), *params(["lockstep_inputs:=[operator_wrench]"])
        ),
        node_command("camera", "--params-file", config("camera"), *params(camera_args)),
        node_command(
            "calibrator",
            "--params-file",
            config("calibrator"),
            *params([f"output:={output}", "timeout:=60.0", *calibrator_args]),
        ),
    ]
    with processes(commands, ros_env(new_domain()), tmp_path) as procs:
        returncode = procs[2].wait(timeout=90 * SPEED_FACTOR)
    log = (tmp_path / "proc2_calibrator.log").read_text()
    assert returncode == 1, log
    assert expected in log, log
    assert not output.exists()
