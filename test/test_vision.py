"""Vision: board detection on rendered images (ROS-free), then the camera + vision nodes as real
processes over DDS with the calibrator's calibration: the task path against the ground truth,
occlusion and the gate, the feedback image of Fig. 7."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # rendering in this process too (before mujoco is imported)

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics
from rcm_surgery.core.task_paths import TaskSpec, to_frame, waypoints
from rcm_surgery.ros.interfaces import LATCHED_QOS
from rcm_surgery.ros.messages import stamp_ns
from rcm_surgery.scenario.board import BoardSpec
from rcm_surgery.scenario.experiment import load_experiment
from rcm_surgery.scenario.experiment import task_specs as load_tasks
from rcm_surgery.scenario.scene import load_scene
from rcm_surgery.vision.calibration import invert, transform_difference
from rcm_surgery.vision.detection import BoardDetector, BoardTracker, Gate
from rcm_surgery.vision.overlay import BLUE, GREEN, TROCAR, draw_feedback
from ros_helpers import Probe, new_domain, node_command, processes, ros_env
from vision_support import calibration_run, config

START_TOOL = np.array([-0.4502, 0.3633, 0.2081])  # config/robot_driver.yaml initial tool position


@pytest.fixture(scope="module")
def world():
    from rcm_surgery.sim.world import build_world

    return build_world("ideal")


@pytest.fixture(scope="module")
def renderer(world):
    from rcm_surgery.sim.camera import SceneRenderer

    renderer = SceneRenderer(world)
    yield renderer
    renderer.close()


def _start_configuration() -> np.ndarray:
    import pinocchio as pin

    rotation = pin.rpy.rpyToMatrix(-2.95, 0.03, 0.36)
    return inverse_kinematics(RobotModel(), START_TOOL, rotation, 0.0, ArmConfiguration(1, -1, 1))


def _true_camera_board(renderer, world) -> np.ndarray:
    return invert(renderer.optical_pose()) @ world.scene.board_pose


# -- ROS-free ---------------------------------------------------------------------------------------
def test_detection_on_a_rendered_image_matches_the_true_pose(renderer, world):
    renderer.set_occluder("none")
    image = renderer.render(_start_configuration())
    assert image.shape == (720, 1280, 3) and image.dtype == np.uint8
    detection = BoardDetector(BoardSpec(), renderer.camera.matrix).detect(image)
    assert Gate().reason(detection) is None
    distance, angle = transform_difference(detection.camera_board, _true_camera_board(renderer, world))
    print(
        f"board pose error {distance * 1e3:.3f} mm, {math.degrees(angle):.3f} deg, {detection.markers} markers, "
        f"reprojection RMS {detection.reprojection_rms:.3f} px"
    )
    assert distance < 1e-3
    assert angle < math.radians(0.5)
    assert detection.markers >= 30


def test_occluders_are_scene_changes_seen_by_the_detector(renderer, world):
    q = _start_configuration()
    detector = BoardDetector(BoardSpec(), renderer.camera.matrix)
    renderer.set_occluder("third")
    third = detector.detect(renderer.render(q))
    assert 15 <= third.markers <= 27, third.markers
    assert Gate().reason(third) is None
    distance, _ = transform_difference(third.camera_board, _true_camera_board(renderer, world))
    assert distance < 1e-3
    renderer.set_occluder("full")
    full = detector.detect(renderer.render(q))
    assert Gate().reason(full) == "no markers"
    renderer.set_occluder("none")
    assert Gate(min_markers=40).reason(detector.detect(renderer.render(q))).startswith("too few markers")
    assert Gate(max_reprojection_error=0.01).reason(third).startswith("reprojection error above gate")


def test_tracker_needs_consistent_estimates_and_reports_moves():
    tracker = BoardTracker(stable_count=3, consistency_distance=1e-3, move_distance=2e-3)
    pose = np.eye(4)
    assert tracker.update(pose) is None and tracker.update(pose) is None
    assert tracker.update(pose) is not None  # the third consistent estimate: stable
    assert tracker.update(pose) is None  # unchanged: nothing to republish
    jumped = pose.copy()
    jumped[0, 3] = 0.01
    assert tracker.update(jumped) is None and tracker.run_length == 1  # inconsistent: the run restarts
    assert tracker.update(jumped) is None
    moved = tracker.update(jumped)
    assert moved is not None and moved[0, 3] == pytest.approx(0.01)
    tracker.reset()
    assert tracker.run_length == 0 and tracker.stable is not None


def test_feedback_overlay_colours_at_projected_points(renderer):
    from rcm_surgery.sim.camera import optical_pose

    base_camera = optical_pose(renderer.world)
    image = np.full((720, 1280, 3), 128, np.uint8)
    path = np.array([[-0.46, 0.38 + 0.01 * i, 0.10] for i in range(5)])
    trail = path + [0.0, 0.0, 0.05]
    trocar = np.array([-0.455, 0.372, 0.159])
    out = draw_feedback(image, renderer.camera, base_camera, desired_path=path, actual_trail=trail, trocar=trocar)
    assert _colour_fraction(out, renderer.camera, base_camera, path, GREEN) == 1.0
    assert _colour_fraction(out, renderer.camera, base_camera, trail, BLUE) == 1.0
    assert _colour_near(out, renderer.camera, base_camera, trocar, TROCAR, radius=12)


# -- helpers of the process tests -------------------------------------------------------------------------
def _is_colour(pixels: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    pixels = pixels.astype(int)
    target = np.array(colour)
    high, low = target > 128, target <= 128
    return np.all(pixels[..., high] >= 180, axis=-1) & np.all(pixels[..., low] <= 90, axis=-1)


def _pixels(camera, base_camera, points) -> np.ndarray:
    return camera.project(to_frame(np.atleast_2d(points), invert(base_camera)))


def _inside(pixels: np.ndarray, margin: int = 0) -> np.ndarray:
    u, v = pixels[:, 0], pixels[:, 1]
    return (u >= margin) & (u < 1280 - margin) & (v >= margin) & (v < 720 - margin)


def _colour_near(image, camera, base_camera, point, colour, radius=4) -> bool:
    ((u, v),) = _pixels(camera, base_camera, point)
    u, v = round(float(u)), round(float(v))
    window = image[max(v - radius, 0) : v + radius + 1, max(u - radius, 0) : u + radius + 1]
    return bool(_is_colour(window, colour).any())


def _colour_fraction(image, camera, base_camera, points, colour, radius=4) -> float:
    hits = [_colour_near(image, camera, base_camera, p, colour, radius) for p in points]
    return float(np.mean(hits))


def _set(probe: Probe, node: str, **values) -> None:
    request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    response = probe.call(SetParameters, f"/{node}/set_parameters", request)
    assert all(r.successful for r in response.results), [r.reason for r in response.results]


def _board_status(array: DiagnosticArray) -> dict | None:
    for status in array.status:
        if status.name == "vision: board":
            values = {kv.key: kv.value for kv in status.values}
            values["level"] = (
                int.from_bytes(status.level, "little") if isinstance(status.level, bytes) else status.level
            )
            values["message"] = status.message
            values["stamp"] = stamp_ns(array.header.stamp)
            return values
    return None


def _truth_path(name: str, repetitions: int) -> np.ndarray:
    spec = load_tasks()[name]
    spec = TaskSpec(spec.shape, spec.size, spec.center, spec.spacing, spec.depth_amplitude, repetitions)
    return to_frame(waypoints(spec), load_scene().board_pose)


def _path_points(path: Path) -> np.ndarray:
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])


class Graph:
    """robot_driver (realtime, manual mode) + camera + vision with the calibrator's calibration."""

    def __init__(self, probe: Probe, calibration_file) -> None:
        self.probe = probe
        self.calibration_file = calibration_file
        self.paths = probe.record(Path, "/surgical_task/path", LATCHED_QOS)
        self.board = probe.record(PoseStamped, "/vision/board_pose", 10)
        self.tool = probe.record(PoseStamped, "/lwr/tool_pose")
        self.status: list[dict] = []
        probe.record(DiagnosticArray, "/diagnostics", 50, keep=False, callback=self._on_diagnostics)
        self.feedback: list[Image] = []
        probe.record(Image, "/vision/feedback", 1, keep=False, callback=self._on_feedback)
        self.wrench = probe.node.create_publisher(WrenchStamped, "/operator/wrench", 10)
        self.trocar_pub = probe.node.create_publisher(PointStamped, "/trocar", LATCHED_QOS)

    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        status = _board_status(array)
        if status is not None:
            self.status.append(status)

    def _on_feedback(self, image: Image) -> None:
        self.feedback[:] = [image]

    def wait_status(self, condition, timeout: float, what: str) -> dict:
        start = len(self.status)
        self.probe.spin_until(lambda: any(condition(s) for s in self.status[start:]), timeout, what)
        return next(s for s in self.status[start:] if condition(s))

    def push(self, force, seconds: float) -> None:
        msg = WrenchStamped()
        msg.header.frame_id = "tool_tip"
        for value, duration in ((force, seconds), ((0.0, 0.0, 0.0), 0.3)):
            msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = value
            for _ in range(max(1, int(duration / 0.02))):
                self.wrench.publish(msg)
                self.probe.spin(0.02)


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    run = calibration_run(tmp_path_factory)
    assert run.returncode == 0, f"the calibration run failed:\n{run.log[-3000:]}"
    domain = new_domain()
    folder = tmp_path_factory.mktemp("vision")
    probe = Probe(domain, "vision_probe")
    graph = Graph(probe, run.output)
    commands = [
        node_command(
            "robot_driver",
            "--params-file",
            config("robot_driver"),
            "-p",
            "synchronization:=realtime",
            "-p",
            "lockstep_inputs:=[]",
        ),
        node_command("camera", "--params-file", config("camera")),
        node_command("vision", "--params-file", config("vision"), "-p", f"calibration:={run.output}"),
    ]
    with processes(commands, ros_env(domain), folder) as procs:
        graph.procs = procs
        graph.folder = folder
        trocar = PointStamped()
        trocar.header.frame_id = "lwr_base_link"
        trocar.point.x, trocar.point.y, trocar.point.z = load_scene().incision.tolist()
        graph.trocar = load_scene().incision
        graph.trocar_pub.publish(trocar)
        graph.wait_status(lambda s: s["message"] == "board tracked", 60, "a stable board estimate")
        # Discovery between the probe and every process (messages before it are lost).
        probe.spin_until(lambda: graph.tool and graph.feedback, 30, "tool poses and feedback images")
        probe.spin_until(lambda: graph.wrench.get_subscription_count() > 0, 30, "the driver's wrench subscription")
        yield graph
        for proc in procs:
            assert proc.poll() is None, f"{proc.args[0]} died"
    probe.close()


# -- processes ------------------------------------------------------------------------------------------
def test_vision_path_matches_the_ground_truth(graph):
    probe = graph.probe
    assert not graph.paths, "no task: no path"
    _set(probe, "vision", task="semicircle", repetitions=2, task_start=3.5)
    probe.spin_until(lambda: graph.paths, 10, "the task path")
    path = graph.paths[-1]
    assert path.header.frame_id == "lwr_base_link"
    assert stamp_ns(path.header.stamp) == 3_500_000_000
    truth = _truth_path("semicircle", 2)
    points = _path_points(path)
    assert points.shape == truth.shape
    error = np.linalg.norm(points - truth, axis=1)
    print(f"vision path vs ground truth: mean {error.mean() * 1e3:.3f} mm, max {error.max() * 1e3:.3f} mm")
    assert error.mean() < 1e-3 and error.max() < 2e-3
    # Stable board, unchanged task: no republishing.
    count = len(graph.paths)
    probe.spin(1.0)
    assert len(graph.paths) == count
    # The board pose in the base frame, stamped like the images.
    board = graph.board[-1]
    position = np.array([board.pose.position.x, board.pose.position.y, board.pose.position.z])
    assert np.linalg.norm(position - load_scene().board_pose[:3, 3]) < 1e-3


def test_feedback_image_shows_trocar_desired_path_and_tool_trail(graph, world, renderer):
    probe = graph.probe
    if not graph.paths:
        _set(probe, "vision", task="semicircle", repetitions=2, task_start=3.5)
        probe.spin_until(lambda: graph.paths, 10, "the task path")
    before = len(graph.tool)
    graph.push((0.0, 3.0, 0.0), 0.5)  # move the tool tip sideways (tool y): a visible trail
    moved = graph.tool[before:]
    end = stamp_ns(moved[-1].header.stamp)
    probe.spin_until(lambda: graph.feedback and stamp_ns(graph.feedback[0].header.stamp) > end, 20, "a new image")
    image_msg = graph.feedback[0]
    assert (image_msg.width, image_msg.height, image_msg.encoding) == (1280, 720, "rgb8")
    image = np.frombuffer(image_msg.data, np.uint8).reshape(720, 1280, 3)
    import cv2

    cv2.imwrite(str(graph.folder / "feedback.png"), image[:, :, ::-1])  # for a look after the run
    stamp = stamp_ns(image_msg.header.stamp)
    trail = np.array(
        [
            [p.pose.position.x, p.pose.position.y, p.pose.position.z]
            for p in graph.tool
            if stamp_ns(p.header.stamp) <= stamp - 50_000_000
        ]
    )
    assert np.linalg.norm(trail[-1] - trail[0]) > 0.01, "the tool tip must have moved"
    # Reproject with the TRUE camera model and pose.
    from rcm_surgery.sim.camera import optical_pose

    camera, base_camera = renderer.camera, optical_pose(world)
    path = _truth_path("semicircle", 1)
    green = _colour_fraction(image, camera, base_camera, path[::10], GREEN)
    inside = trail[_inside(_pixels(camera, base_camera, trail), margin=10)]
    assert len(inside) > 100
    blue = _colour_fraction(image, camera, base_camera, inside[::20], BLUE)
    print(f"green along the desired path {green:.2f}, blue along the trail {blue:.2f}")
    assert green > 0.9 and blue > 0.9
    assert _colour_near(image, camera, base_camera, graph.trocar, TROCAR, radius=12)
    # ...and not everywhere: the board region is not painted.
    assert _is_colour(image, GREEN).mean() < 0.01 and _is_colour(image, BLUE).mean() < 0.01


def test_a_third_of_the_markers_occluded_still_passes_the_gate(graph):
    probe = graph.probe
    _set(probe, "camera", occluder="third")
    try:
        status = graph.wait_status(lambda s: 0 < int(s["markers"]) < 30, 20, "occluded detections")
        assert status["level"] == 0 and status["message"] in ("board tracked", "board not yet stable"), status
        status = graph.wait_status(lambda s: int(s["markers"]) < 30 and s["message"] == "board tracked", 20, "tracked")
        assert float(status["reprojection_rms_px"]) < 1.0
        stamp = status["stamp"]
        probe.spin_until(lambda: graph.board and stamp_ns(graph.board[-1].header.stamp) >= stamp, 10, "board pose")
        board = graph.board[-1]
        position = np.array([board.pose.position.x, board.pose.position.y, board.pose.position.z])
        assert np.linalg.norm(position - load_scene().board_pose[:3, 3]) < 1.5e-3
    finally:
        _set(probe, "camera", occluder="none")


def test_hidden_board_publishes_no_path_and_says_why(graph):
    probe = graph.probe
    _set(probe, "camera", occluder="full")
    try:
        status = graph.wait_status(lambda s: s["message"] == "no markers", 20, "'no markers' in /diagnostics")
        assert status["level"] == 1  # WARN
        count = len(graph.paths)
        _set(probe, "vision", task="triangle", repetitions=1, task_start=9.0)  # no board: must wait
        status = graph.wait_status(lambda s: s["message"] == "no markers", 10, "still hidden")
        probe.spin(1.0)
        assert len(graph.paths) == count, "a path was published without a valid board estimate"
        assert graph.status[-1]["path_pending"] == "True"
    finally:
        _set(probe, "camera", occluder="none")
    probe.spin_until(lambda: len(graph.paths) > count, 20, "the pending path once the board is seen again")
    path = graph.paths[-1]
    assert stamp_ns(path.header.stamp) == 9_000_000_000
    error = np.linalg.norm(_path_points(path) - _truth_path("triangle", 1), axis=1)
    assert error.mean() < 1e-3 and error.max() < 2e-3


def test_bad_parameters_are_rejected(graph):
    probe = graph.probe
    request = SetParameters.Request(parameters=[Parameter("task", value="circle").to_parameter_msg()])
    result = probe.call(SetParameters, "/vision/set_parameters", request).results[0]
    assert not result.successful and "unknown task" in result.reason
    request = SetParameters.Request(parameters=[Parameter("occluder", value="half").to_parameter_msg()])
    assert not probe.call(SetParameters, "/camera/set_parameters", request).results[0].successful


def test_vision_experiment_files_name_known_tasks():
    """``task_source: vision`` experiments: the operator sets /vision's task, repetitions, task_start."""
    tasks = load_tasks()
    for name in ("experiment2", "experiment2_short"):
        experiment = load_experiment(name)
        for action in experiment.actions:
            if action.kind == "task":
                assert action.args["name"] in tasks
