"""Board-to-base calibration (paper Sec. 4.2: "estimated through a calibration process"), ROS-free.

Procedure (the calibrator node): the operator hand-guides the tool tip, in manual mode, onto
known points of the marker board (the board's outer corners); the robot's forward kinematics
gives each touched point in the base frame. Rigid point registration (Kabsch / Umeyama without
scale) of the board-frame points onto the touched points gives T_base_board and a residual.
The camera's detection of the same board gives T_camera_board, hence
T_base_camera = T_base_board inv(T_camera_board): from then on the vision node expresses any
detected board pose in the base frame.

The simulated hand that touches the points is ``rcm_surgery.sim.human.TouchSequence``; what
enters the calibration is only what the robot measures (FK of its joints).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from rcm_surgery.core.validation import finite_array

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
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read calibration {path}: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path}: not a calibration file of format {FORMAT}")
    try:
        return _calibration(data)
    except (KeyError, TypeError, AttributeError, OverflowError) as exc:
        raise ValueError(f"{path}: malformed calibration ({type(exc).__name__}: {exc})") from exc


def _calibration(data: dict) -> Calibration:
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
