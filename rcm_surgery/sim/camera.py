"""The simulated webcam: renders its own copy of the MuJoCo world, headless (MUJOCO_GL=egl), ROS-free.

Its intrinsics: ``rcm_surgery.core.camera_model`` (principal point ((w - 1) / 2, (h - 1) / 2)).

Test hook: an opaque occluder placed over the board in this copy of the world (``third``: a
plate over about a third of the markers; ``full``: the whole board), rendered like any
geometry, with depth, so that the detector sees a real scene change.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless; must precede the first import of mujoco

import mujoco
import numpy as np

from rcm_surgery.core.camera_model import CameraModel, camera_model
from rcm_surgery.sim.world import World

OCCLUDERS = ("none", "third", "full")
OCCLUDER_RGBA = (0.35, 0.3, 0.25, 1.0)


def world_camera_model(world: World, width: int | None = None, height: int | None = None) -> CameraModel:
    """The world camera's model at its scene resolution (or another one)."""
    w, h = world.scene.camera_resolution
    return camera_model(float(world.model.cam_fovy[world.camera]), width or w, height or h)


def optical_pose(world: World, data: mujoco.MjData | None = None) -> np.ndarray:
    """TRUE T_world_optical of the world camera (REP-104 optical frame: x right, y down, z forward).

    MuJoCo's camera frame has x right, y up and looks along -z. Ground truth of the simulator:
    for tests and the simulated camera only, never for the vision node.
    """
    if data is None:
        data = mujoco.MjData(world.model)
        mujoco.mj_kinematics(world.model, data)
        mujoco.mj_camlight(world.model, data)
    transform = np.eye(4)
    transform[:3, :3] = data.cam_xmat[world.camera].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    transform[:3, 3] = data.cam_xpos[world.camera]
    return transform


def occluder_boxes(kind: str, board_pose: np.ndarray, board_size: tuple[float, float]) -> list[tuple]:
    """Boxes (centre, 3x3 rotation, half sizes) in the world for an occluder kind.

    ``third``: a 2 mm plate lying on the board over its first marker row and half the second
    (board y from -1 cm to 5.1 cm of 24.6 cm: 10 of the 35 markers, 11 in perspective);
    ``full``: a plate 1 cm above the board, 2 cm wider than it on every side.
    """
    if kind not in OCCLUDERS:
        raise ValueError(f"occluder must be one of {OCCLUDERS}, got {kind!r}")
    if kind == "none":
        return []
    sx, sy = board_size
    if kind == "third":
        lo, hi, lift, thickness = np.array([-0.01, -0.01]), np.array([sx + 0.01, 0.051]), 0.0, 0.002
    else:
        lo, hi, lift, thickness = np.array([-0.02, -0.02]), np.array([sx + 0.02, sy + 0.02]), 0.01, 0.004
    # Board z points into the board: "above" is -z.
    center_board = np.array([*(lo + hi) / 2.0, -(lift + thickness / 2.0)])
    center = board_pose[:3, :3] @ center_board + board_pose[:3, 3]
    half = np.array([*(hi - lo) / 2.0, thickness / 2.0])
    return [(center, board_pose[:3, :3].copy(), half)]


class SceneRenderer:
    """Renders the world camera at a joint configuration (its own MjData), with an optional occluder."""

    def __init__(self, world: World, width: int | None = None, height: int | None = None) -> None:
        self.world = world
        self.camera = world_camera_model(world, width, height)
        model = world.model
        if self.camera.width > model.vis.global_.offwidth or self.camera.height > model.vis.global_.offheight:
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.camera.width)
            model.vis.global_.offheight = max(model.vis.global_.offheight, self.camera.height)
        self.data = mujoco.MjData(model)
        self.renderer = mujoco.Renderer(model, self.camera.height, self.camera.width)
        self.occluder = "none"
        self._boxes: list[tuple] = []

    def set_occluder(self, kind: str) -> None:
        self._boxes = occluder_boxes(kind, self.world.scene.board_pose, self.world.scene.board.size)
        self.occluder = kind

    def pose(self, q: np.ndarray) -> None:
        """Place the robot at joint positions ``q`` (kinematics only)."""
        self.data.qpos[self.world.qpos_index] = q
        mujoco.mj_kinematics(self.world.model, self.data)
        mujoco.mj_camlight(self.world.model, self.data)

    def render(self, q: np.ndarray | None = None) -> np.ndarray:
        """(height, width, 3) uint8 RGB image of the world camera."""
        if q is not None:
            self.pose(q)
        renderer = self.renderer
        renderer.update_scene(self.data, camera=self.world.camera)
        scene = renderer.scene
        for center, rotation, half in self._boxes:
            if scene.ngeom >= scene.maxgeom:
                break
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                mujoco.mjtGeom.mjGEOM_BOX,
                half,
                center,
                rotation.ravel(),
                np.array(OCCLUDER_RGBA, dtype=np.float32),
            )
            scene.ngeom += 1
        return renderer.render()

    def optical_pose(self) -> np.ndarray:
        """TRUE T_world_optical (see ``optical_pose``)."""
        return optical_pose(self.world, self.data)

    def close(self) -> None:
        self.renderer.close()
