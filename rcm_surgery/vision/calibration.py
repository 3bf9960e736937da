"""Board-to-base calibration (paper Sec. 4.2: "estimated through a calibration process"), ROS-free.

Procedure (the calibrator node): the operator hand-guides the tool tip, in manual mode, onto
known points of the marker board (the board's outer corners); the robot's forward kinematics
gives each touched point in the base frame. Rigid point registration (Kabsch / Umeyama without
scale) of the board-frame points onto the touched points gives T_base_board and a residual.
The camera's detection of the same board gives T_camera_board, hence
T_base_camera = T_base_board inv(T_camera_board): from then on the vision node expresses any
detected board pose in the base frame.

The simulated hand (``TouchSequence``) is told where the points are, as a human sees them on
the real board; what enters the calibration is only what the robot measures (FK of its joints).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from rcm_surgery.core.validation import finite_array
from rcm_surgery.sim.experiment import GuidingHand, HandGuiding

FORMAT = "rcm_surgery/calibration/1"


# -- registration -------------------------------------------------------------------------------
def rigid_registration(source: object, target: object) -> tuple[np.ndarray, np.ndarray]:
    """T (4x4) minimising sum |T source_i - target_i|^2 over rotations and translations (no scale).

    Kabsch / Umeyama: SVD of the cross-covariance, with the reflection case corrected.
    Returns (T, residuals) with residuals_i = |T source_i - target_i| (m). Needs at least three
    non-collinear points.
    """
    src = finite_array(source, "source")
    dst = finite_array(target, "target")
    if src.ndim != 2 or src.shape[1] != 3 or src.shape != dst.shape:
        raise ValueError(f"source and target must be (n, 3) arrays of the same shape, got {src.shape}, {dst.shape}")
    if len(src) < 3:
        raise ValueError(f"rigid registration needs at least 3 points, got {len(src)}")
    src_mean, dst_mean = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - src_mean, dst - dst_mean
    spread = np.linalg.svd(a, compute_uv=False)
    if spread[1] < 1e-6 * max(spread[0], 1e-12):
        raise ValueError("rigid registration needs non-collinear points")
    u, _, vt = np.linalg.svd(a.T @ b)
    d = 1.0 if np.linalg.det(vt.T @ u.T) >= 0.0 else -1.0
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = dst_mean - rotation @ src_mean
    residuals = np.linalg.norm(src @ rotation.T + transform[:3, 3] - dst, axis=1)
    return transform, residuals


def invert(transform: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    inverse = np.eye(4)
    inverse[:3, :3] = transform[:3, :3].T
    inverse[:3, 3] = -transform[:3, :3].T @ transform[:3, 3]
    return inverse


def camera_in_base(base_board: np.ndarray, camera_board: np.ndarray) -> np.ndarray:
    """T_base_camera = T_base_board inv(T_camera_board)."""
    return base_board @ invert(camera_board)


def rotation_angle(rotation: np.ndarray) -> float:
    """Angle (rad) of a rotation matrix."""
    return math.acos(max(-1.0, min(1.0, (float(np.trace(rotation)) - 1.0) / 2.0)))


def transform_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(translation distance in m, rotation angle in rad) between two rigid transforms."""
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), rotation_angle(a[:3, :3].T @ b[:3, :3])


def board_corners(size: tuple[float, float]) -> np.ndarray:
    """The board's four outer corners (board frame, on its surface z = 0), in touching order."""
    sx, sy = size
    return np.array([[sx, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, sy, 0.0], [sx, sy, 0.0]])


# -- the calibration file -------------------------------------------------------------------------
@dataclass
class Calibration:
    """Result of the calibration; written to / read from YAML (``save``, ``load``)."""

    base_board: np.ndarray  # T_base_board (4x4)
    base_camera: np.ndarray  # T_base_camera (4x4)
    camera_board: np.ndarray  # T_camera_board at calibration time (4x4, the detection)
    board_points: np.ndarray  # (n, 3) board frame, the touched points' coordinates on the board
    touched_points: np.ndarray  # (n, 3) base frame, forward kinematics of the tool tip
    residuals: np.ndarray  # (n,) m
    camera_matrix: np.ndarray  # 3x3 intrinsics used for the detection
    image_size: tuple[int, int]  # width, height
    board: dict = field(default_factory=dict)  # dictionary, markers, marker_length, marker_separation
    detection: dict = field(default_factory=dict)  # frames, markers, reprojection error, spread
    tool_tip_offset: float = 0.0  # m along the tool axis beyond the tip (0: the tip itself touched)

    @property
    def residual_rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def residual_max(self) -> float:
        return float(np.max(self.residuals))

    def to_dict(self) -> dict:
        def matrix(m: np.ndarray) -> list:
            return [[float(v) for v in row] for row in np.asarray(m)]

        return {
            "format": FORMAT,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "frames": {
                "base": "lwr_base_link",
                "board": "aruco_board (OpenCV board frame)",
                "camera": "webcam_optical",
            },
            "T_base_board": matrix(self.base_board),
            "T_base_camera": matrix(self.base_camera),
            "T_camera_board": matrix(self.camera_board),
            "board_points": matrix(self.board_points),
            "touched_points": matrix(self.touched_points),
            "residuals_mm": [round(float(r) * 1e3, 6) for r in self.residuals],
            "residual_rms_mm": round(self.residual_rms * 1e3, 6),
            "residual_max_mm": round(self.residual_max * 1e3, 6),
            "tool_tip_offset": float(self.tool_tip_offset),
            "camera": {
                "width": int(self.image_size[0]),
                "height": int(self.image_size[1]),
                "K": matrix(self.camera_matrix),
            },
            "board": dict(self.board),
            "detection": dict(self.detection),
        }

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        with open(tmp, "w", encoding="utf-8") as handle:
            handle.write(
                "# Board-to-base calibration (rcm_surgery calibrator). Transforms T_a_b map b coordinates to a.\n"
            )
            yaml.safe_dump(self.to_dict(), handle, sort_keys=False, default_flow_style=None, width=120)
        tmp.replace(path)
        return path


def _rigid(value: object, name: str) -> np.ndarray:
    matrix = finite_array(value, name, (4, 4))
    rotation = matrix[:3, :3]
    if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-6 or np.linalg.det(rotation) < 0.0:
        raise ValueError(f"{name} is not a rigid transform")
    if np.abs(matrix[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-12:
        raise ValueError(f"{name}: last row must be [0, 0, 0, 1]")
    return matrix


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration file; raises ValueError (with the reason) on a bad file."""
    try:
        with open(path, encoding="utf-8") as handle:
            data = yaml.safe_load(handle)
    except OSError as exc:
        raise ValueError(f"cannot read calibration {path}: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path}: not a calibration file of format {FORMAT}")
    camera = data.get("camera", {})
    return Calibration(
        base_board=_rigid(data["T_base_board"], "T_base_board"),
        base_camera=_rigid(data["T_base_camera"], "T_base_camera"),
        camera_board=_rigid(data["T_camera_board"], "T_camera_board"),
        board_points=finite_array(data["board_points"], "board_points"),
        touched_points=finite_array(data["touched_points"], "touched_points"),
        residuals=np.asarray(data["residuals_mm"], dtype=float) * 1e-3,
        camera_matrix=finite_array(camera.get("K", np.eye(3)), "K", (3, 3)),
        image_size=(int(camera.get("width", 0)), int(camera.get("height", 0))),
        board=dict(data.get("board", {})),
        detection=dict(data.get("detection", {})),
        tool_tip_offset=float(data.get("tool_tip_offset", 0.0)),
    )


# -- the simulated operator touching the points ---------------------------------------------------
@dataclass(frozen=True)
class TouchSettings:
    """How the (simulated) operator touches the points; times in s of sim time."""

    approach_height: float = 0.03  # m above each point: approach from above, then descend
    approach_tolerance: float = 0.002  # m: close enough to the approach point to descend
    tolerance: float = 5e-5  # m: the tip is on the point
    speed_tolerance: float = 2e-4  # m/s: the tip is at rest
    settle_time: float = 0.3  # s on the point and at rest before recording
    record_time: float = 0.1  # s averaged forward kinematics
    point_timeout: float = 20.0  # s to touch one point, else the calibration fails
    orientation_stiffness: float = 10.0  # N m/rad: the hand keeps the tool vertical (within ~17 deg in transit)
    orientation_damping: float = 1.0  # N m s/rad
    max_torque: float = 4.0  # N m
    hand: HandGuiding = field(
        default_factory=lambda: HandGuiding(stiffness=300.0, integral=600.0, damping=30.0, max_force=10.0)
    )


@dataclass
class TouchStep:
    """One cycle's hand wrench (base frame, at the tool tip) and what happened."""

    force: np.ndarray
    torque: np.ndarray
    event: str | None = None


class TouchSequence:
    """The operator's hand touching ``goals`` (base frame, where the operator sees them) one by one.

    Per point: approach ``approach_height`` above it, descend onto it, wait until the tip is
    on it and at rest, record the mean forward-kinematics tip over ``record_time``, lift.
    After the last point the tool is lifted again and ``done`` becomes true.
    """

    def __init__(self, goals: np.ndarray, settings: TouchSettings, period: float) -> None:
        self.goals = finite_array(goals, "goals")
        self.settings = settings
        self.period = period
        self.index = 0
        self.phase = "approach"  # approach, touch, record, lift, done, failed
        self.phase_start: float | None = None
        self.point_start: float | None = None
        self.settled_since: float | None = None
        self.samples: list[np.ndarray] = []
        self.touched: list[np.ndarray] = []
        self.failure = ""
        self.hand = GuidingHand(settings.hand, period)

    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def failed(self) -> bool:
        return self.phase == "failed"

    def _up(self, point: np.ndarray) -> np.ndarray:
        return point + np.array([0.0, 0.0, self.settings.approach_height])

    def _goal(self) -> np.ndarray:
        if self.phase in ("touch", "record"):
            return self.goals[self.index]
        index = min(self.index, len(self.goals) - 1)
        return self._up(self.goals[index])

    def _enter(self, phase: str, t: float) -> None:
        self.phase, self.phase_start, self.settled_since = phase, t, None
        self.hand = GuidingHand(self.settings.hand, self.period)  # a new move: no integral carried over

    def upright_torque(self, tool_axis: np.ndarray, angular_velocity: np.ndarray) -> np.ndarray:
        """Torque (base frame) of the hand keeping the tool shaft vertical (tip down), saturated."""
        s = self.settings
        torque = (
            s.orientation_stiffness * np.cross(tool_axis, [0.0, 0.0, -1.0]) - s.orientation_damping * angular_velocity
        )
        norm = float(np.linalg.norm(torque))
        return torque if norm <= s.max_torque else torque * (s.max_torque / norm)

    def step(
        self, t: float, tip: np.ndarray, tip_velocity: np.ndarray, tool_axis: np.ndarray, angular_velocity: np.ndarray
    ) -> TouchStep:
        """The hand's wrench for this cycle, given the measured tip (FK) and its velocity."""
        s = self.settings
        if self.phase_start is None:
            self.phase_start = self.point_start = t
        if self.phase in ("done", "failed"):
            return TouchStep(np.zeros(3), np.zeros(3))
        event = None
        goal = self._goal()
        distance = float(np.linalg.norm(goal - tip))
        speed = float(np.linalg.norm(tip_velocity))
        if self.phase in ("approach", "touch", "record") and t - self.point_start > s.point_timeout:
            self.phase = "failed"
            self.failure = (
                f"point {self.index} (base {np.round(self.goals[self.index], 4).tolist()}) not touched within "
                f"{s.point_timeout} s: the tip stopped {distance * 1e3:.2f} mm from its goal in phase {self.phase}"
            )
            return TouchStep(np.zeros(3), np.zeros(3), "failed")
        if self.phase == "approach" and distance < s.approach_tolerance:
            self._enter("touch", t)
        elif self.phase == "touch":
            on_point = distance < s.tolerance and speed < s.speed_tolerance
            self.settled_since = (self.settled_since if self.settled_since is not None else t) if on_point else None
            if self.settled_since is not None and t - self.settled_since >= s.settle_time:
                self.phase, self.phase_start, self.samples = "record", t, []  # keep the hand as it is
        if self.phase == "record":
            self.samples.append(np.array(tip, dtype=float))
            if t - self.phase_start >= s.record_time - 1e-9:
                self.touched.append(np.mean(self.samples, axis=0))
                event = f"point {self.index} touched"
                self._enter("lift", t)
        elif self.phase == "lift" and distance < s.approach_tolerance:
            self.index += 1
            self.point_start = t
            if self.index >= len(self.goals):
                self.phase = "done"
                return TouchStep(np.zeros(3), np.zeros(3), "done")
            self._enter("approach", t)
        force = self.hand.force(tip, tip_velocity, self._goal())
        return TouchStep(force, self.upright_torque(tool_axis, angular_velocity), event)
