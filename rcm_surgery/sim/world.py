"""The MuJoCo world: the robot from the one URDF, plus table, patient, ArUco board and camera.

Physics step 1 ms. Robot geoms do not collide (contacts are not part of the paper's
experiments; the operator's hand is an applied wrench). Joint torques enter through
``qfrc_applied``; plant-model differences come from a realism profile.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from rcm_surgery.description import TOOL_TIP_FRAME, armature_values, robot_description
from rcm_surgery.scenario.board import BoardGeometry
from rcm_surgery.scenario.scene import BOARD_THICKNESS, Scene, load_scene
from rcm_surgery.sim.profile import RealismProfile, load_profile

PHYSICS_STEP = 0.001  # s
CAMERA_NAME = "webcam"
ROBOT_RGBA = (1.0, 0.45, 0.05, 1.0)  # KUKA orange
TOOL_RGBA = (0.75, 0.75, 0.8, 1.0)


def board_image(board: BoardGeometry) -> np.ndarray:
    """Grayscale image of the grid board (OpenCV), exactly board.size at texture_size pixels."""
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
    grid = cv2.aruco.GridBoard(board.markers, board.marker_length, board.marker_separation, dictionary)
    return grid.generateImage(board.texture_size, marginSize=0, borderBits=1)


def look_at_quaternion(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """MuJoCo camera quaternion (w, x, y, z) looking from ``position`` at ``target``, world z up."""
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rotation = np.column_stack((right, up, -forward))  # camera x right, y up, looks along -z
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    return quat


@dataclass
class World:
    """A compiled world and the indices the driver and camera need."""

    model: mujoco.MjModel
    scene: Scene
    profile: RealismProfile
    joint_names: tuple[str, ...]
    qpos_index: np.ndarray
    dof_index: np.ndarray
    tool_tip_body: int
    camera: int

    def body_id(self, name: str) -> int:
        # MuJoCo reads the name as a C string: "lwr_link_4\0x" would be found as lwr_link_4.
        index = -1 if "\x00" in name else mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if index < 0:
            raise ValueError(f"unknown body {name!r}")
        return index


def _robot_spec(urdf_text: str, profile: RealismProfile) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_string(urdf_text)
    spec.compiler.fusestatic = False  # keep tool_link and tool_tip as bodies (frames)
    spec.compiler.discardvisual = False  # URDF import would drop the non-colliding geoms
    armature = armature_values(urdf_text)
    for index, joint in enumerate(spec.joints):
        joint.armature = armature.get(joint.name, 0.0)
        joint.frictionloss = float(profile.coulomb_friction[index])
        joint.damping = [float(profile.viscous_friction[index]), 0.0, 0.0]
    links = [b for b in spec.bodies if b.name.startswith("lwr_link_")]
    for body, scale in zip(links, profile.mass_scale, strict=True):
        body.mass *= float(scale)
        body.fullinertia = [float(i) * float(scale) for i in body.fullinertia]
    for geom in spec.geoms:
        geom.contype = 0
        geom.conaffinity = 0
        geom.rgba = TOOL_RGBA if geom.parent.name == "tool_link" else ROBOT_RGBA
    return spec


def _add_scene(spec: mujoco.MjSpec, scene: Scene) -> None:
    spec.option.timestep = PHYSICS_STEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    width, height = scene.camera_resolution
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    spec.visual.quality.shadowsize = 0  # shadows off: 1280x720 renders in ~12 ms (docs/reference.md section 8)
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    world = spec.worldbody
    world.add_light(pos=[-0.5, 0.2, 2.0], dir=[0.0, 0.0, -1.0], diffuse=[0.6, 0.6, 0.6], castshadow=False)

    def box(name: str, center: list[float], half: list[float], rgba: list[float]) -> None:
        world.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=center, size=half, rgba=rgba, contype=0, conaffinity=0
        )

    top = scene.table_top_z
    table_half = [*(scene.table_size / 2.0), 0.02]
    box("table", [*scene.table_center, top - 0.02], table_half, [0.55, 0.6, 0.65, 1.0])
    p_half = scene.patient_size / 2.0
    box("patient", [*scene.patient_center, top + p_half[2]], list(p_half), [0.93, 0.75, 0.65, 0.35])
    world.add_geom(
        name="incision",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=scene.incision,
        size=[0.004, 0, 0],
        rgba=[0.8, 0.05, 0.05, 1.0],
        contype=0,
        conaffinity=0,
    )

    image = board_image(scene.board)
    texture = spec.add_texture(
        name="aruco_board", type=mujoco.mjtTexture.mjTEXTURE_2D, width=image.shape[1], height=image.shape[0], nchannel=3
    )
    texture.data = np.repeat(image[:, :, None], 3, axis=2).tobytes()
    material = spec.add_material(name="aruco_board")
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "aruco_board"
    material.texrepeat = [1.0, 1.0]
    material.texuniform = False
    # The board plate; its textured top face spans exactly the board, board frame per scene.board_pose.
    size_x, size_y = scene.board.size
    pose = scene.board_pose
    center = pose[:3, :3] @ np.array([size_x / 2.0, size_y / 2.0, 0.0]) + pose[:3, 3]
    # MuJoCo plane: +z normal, texture u along +x, v along -y (image rows downwards = board y).
    frame = np.column_stack((pose[:3, 0], -pose[:3, 1], -pose[:3, 2]))
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, frame.ravel())
    world.add_geom(
        name="aruco_board",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=center,
        quat=quat,
        size=[size_x / 2.0, size_y / 2.0, 0.01],
        material="aruco_board",
        contype=0,
        conaffinity=0,
    )
    box(
        "board_plate",
        [*center[:2], top + BOARD_THICKNESS / 2.0 - 0.0005],
        [size_x / 2.0 + 0.01, size_y / 2.0 + 0.01, BOARD_THICKNESS / 2.0 - 0.0005],
        [0.2, 0.2, 0.2, 1.0],
    )
    fovy = scene.camera_fovy_deg
    world.add_camera(
        name=CAMERA_NAME,
        pos=scene.camera_position,
        quat=look_at_quaternion(scene.camera_position, scene.camera_target),
        fovy=fovy,
    )


def build_world(
    profile: RealismProfile | str = "ideal", scene: Scene | None = None, urdf_text: str | None = None
) -> World:
    """Compile the robot (from the URDF) and the scene into a MuJoCo model."""
    profile = load_profile(profile) if isinstance(profile, str) else profile
    scene = scene or load_scene()
    urdf_text = urdf_text or robot_description()
    spec = _robot_spec(urdf_text, profile)
    _add_scene(spec, scene)
    model = spec.compile()
    names = tuple(j.name for j in spec.joints)
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
    return World(
        model=model,
        scene=scene,
        profile=profile,
        joint_names=names,
        qpos_index=np.array([model.jnt_qposadr[j] for j in joint_ids]),
        dof_index=np.array([model.jnt_dofadr[j] for j in joint_ids]),
        tool_tip_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TOOL_TIP_FRAME),
        camera=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME),
    )
