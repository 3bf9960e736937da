"""Pinhole camera model of the simulated webcam (OpenCV conventions), ROS-free and MuJoCo-free.

MuJoCo renders a pinhole with square pixels and the optical axis through the image centre,
no distortion. In OpenCV's pixel convention (pixel (0, 0) centred at (0, 0)) the principal
point is ((width - 1) / 2, (height - 1) / 2): the GL frustum is symmetric about the window
centre, which lies half a pixel before pixel index width / 2. (Measured: with width / 2 the
board pose estimated from a rendered image is 0.5 mm further off the truth.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics of the rendered images (OpenCV conventions, plumb_bob, zero distortion)."""

    width: int
    height: int
    matrix: np.ndarray  # 3x3 K

    @property
    def distortion(self) -> np.ndarray:
        return np.zeros(5)

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """(n, 2) pixel coordinates of (n, 3) points in the optical frame (z forward); NaN behind the camera."""
        points = np.atleast_2d(np.asarray(points_camera, dtype=float))
        z = points[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (points[:, :2] / z[:, None]) @ self.matrix[:2, :2].T + self.matrix[:2, 2]
        uv[~(z > 1e-6)] = np.nan
        return uv


def camera_model(fovy_deg: float, width: int, height: int) -> CameraModel:
    """Intrinsics of a MuJoCo camera of vertical field of view ``fovy_deg`` rendered at width x height."""
    focal = 0.5 * height / math.tan(0.5 * math.radians(fovy_deg))
    matrix = np.array([[focal, 0.0, (width - 1) / 2.0], [0.0, focal, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    return CameraModel(int(width), int(height), matrix)
