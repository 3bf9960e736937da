"""The visual feedback of paper Fig. 7 (bottom), ROS-free: trocar P_t, desired path (green),
actual tool-tip path (blue), projected into the camera image with the camera model and the
calibrated camera pose; and the task paths from the estimated board pose."""

from __future__ import annotations

import cv2
import numpy as np

from rcm_surgery.core.camera_model import CameraModel
from rcm_surgery.core.task_paths import to_frame
from rcm_surgery.vision.calibration import invert

GREEN = (0, 255, 0)  # RGB
BLUE = (0, 0, 255)
TROCAR = (255, 230, 0)  # yellow ring and cross
TEXT = (255, 255, 255)


def project(camera: CameraModel, camera_base: np.ndarray, points_base: np.ndarray) -> np.ndarray:
    """(n, 2) pixels of base-frame points through T_camera_base; NaN behind the camera."""
    points = np.atleast_2d(np.asarray(points_base, dtype=float))
    if len(points) == 0:
        return np.zeros((0, 2))
    return camera.project(to_frame(points, camera_base))


def _polyline(image: np.ndarray, pixels: np.ndarray, color: tuple[int, int, int], thickness: int) -> None:
    h, w = image.shape[:2]
    ok = np.all(np.isfinite(pixels), axis=1) & (np.abs(pixels[:, 0]) < 8 * w) & (np.abs(pixels[:, 1]) < 8 * h)
    # Split at invalid points so that a hidden part is not bridged by a straight line.
    start = 0
    for end in [*np.flatnonzero(~ok), len(pixels)]:
        piece = pixels[start:end]
        if len(piece) >= 2:
            cv2.polylines(image, [np.round(piece * 16).astype(np.int32)], False, color, thickness, cv2.LINE_AA, 4)
        elif len(piece) == 1:
            cv2.circle(image, tuple(np.round(piece[0] * 16).astype(int)), thickness * 16, color, -1, cv2.LINE_AA, 4)
        start = end + 1


def draw_feedback(
    image: np.ndarray,
    camera: CameraModel,
    base_camera: np.ndarray,
    desired_path: np.ndarray | None = None,
    desired_trail: np.ndarray | None = None,
    actual_trail: np.ndarray | None = None,
    trocar: np.ndarray | None = None,
    status: str = "",
) -> np.ndarray:
    """A copy of the RGB ``image`` with the paper's Fig. 7 overlay.

    Desired task path (7 px) and desired-pose history (5 px) in green, tool-tip trail (2 px)
    in blue on top, the trocar P_t as a yellow ring with a cross and its label, a status line.
    """
    out = np.ascontiguousarray(image).copy()
    camera_base = invert(base_camera)
    # The actual path lies within millimetres of the desired one: green wide, blue narrow on top.
    if desired_path is not None and len(desired_path):
        _polyline(out, project(camera, camera_base, desired_path), GREEN, 7)
    if desired_trail is not None and len(desired_trail):
        _polyline(out, project(camera, camera_base, desired_trail), GREEN, 5)
    if actual_trail is not None and len(actual_trail):
        _polyline(out, project(camera, camera_base, actual_trail), BLUE, 2)
    if trocar is not None:
        uv = project(camera, camera_base, trocar[None, :])[0]
        if np.all(np.isfinite(uv)):
            u, v = (round(float(c)) for c in uv)
            cv2.circle(out, (u, v), 9, TROCAR, 2, cv2.LINE_AA)
            cv2.line(out, (u - 14, v), (u + 14, v), TROCAR, 1, cv2.LINE_AA)
            cv2.line(out, (u, v - 14), (u, v + 14), TROCAR, 1, cv2.LINE_AA)
            cv2.putText(out, "P_t", (u + 12, v - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.6, TROCAR, 2, cv2.LINE_AA)
    if status:
        cv2.putText(out, status, (12, out.shape[0] - 14), cv2.FONT_HERSHEY_SIMPLEX, 0.6, TEXT, 1, cv2.LINE_AA)
    return out
