"""The simulated operating room's ground truth (config/scene.yaml): board, incision, camera."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcm_surgery.config import load_yaml
from rcm_surgery.vision.detection import BoardSpec


@dataclass(frozen=True)
class BoardGeometry(BoardSpec):
    """The ArUco grid board as printed on the table: BoardSpec plus its texture resolution."""

    pixels_per_marker: int = 120

    @property
    def texture_size(self) -> tuple[int, int]:
        """(width, height) in pixels of the generated board image."""
        scale = self.pixels_per_marker / self.marker_length
        return tuple(round(extent * scale) for extent in self.size)


@dataclass(frozen=True)
class Scene:
    table_top_z: float
    table_center: np.ndarray
    table_size: np.ndarray
    patient_center: np.ndarray
    patient_size: np.ndarray
    incision: np.ndarray
    board: BoardGeometry
    board_pose: np.ndarray  # 4x4 T_world_board
    camera_position: np.ndarray
    camera_target: np.ndarray
    camera_fovy_deg: float
    camera_resolution: tuple[int, int]  # width, height


def board_transform(origin_xy: list[float], yaw: float, surface_z: float) -> np.ndarray:
    """T_world_board for a board lying face up: board x = world x, board y = -world y at yaw 0."""
    c, s = math.cos(yaw), math.sin(yaw)
    x_axis = np.array([c, s, 0.0])
    y_axis = -np.array([-s, c, 0.0])
    transform = np.eye(4)
    transform[:3, :3] = np.column_stack((x_axis, y_axis, np.cross(x_axis, y_axis)))
    transform[:3, 3] = [origin_xy[0], origin_xy[1], surface_z]
    return transform


BOARD_THICKNESS = 0.002  # m, the board's plate on the table


def load_scene(name: str = "scene.yaml") -> Scene:
    data = load_yaml(name)
    table, patient, board, camera = data["table"], data["patient"], data["board"], data["camera"]
    geometry = BoardGeometry(
        dictionary=board["dictionary"],
        markers=tuple(board["markers"]),
        marker_length=float(board["marker_length"]),
        marker_separation=float(board["marker_separation"]),
        pixels_per_marker=int(board["texture_pixels_per_marker"]),
    )
    top = float(table["top_z"])
    return Scene(
        table_top_z=top,
        table_center=np.array(table["center"], dtype=float),
        table_size=np.array(table["size"], dtype=float),
        patient_center=np.array(patient["center"], dtype=float),
        patient_size=np.array(patient["size"], dtype=float),
        incision=np.array(patient["incision"], dtype=float),
        board=geometry,
        board_pose=board_transform(board["origin"], float(board["yaw"]), top + BOARD_THICKNESS),
        camera_position=np.array(camera["position"], dtype=float),
        camera_target=np.array(camera["target"], dtype=float),
        camera_fovy_deg=float(camera["fovy_deg"]),
        camera_resolution=(int(camera["width"]), int(camera["height"])),
    )
