"""The robot's initial configuration: given joints, or a tool-tip pose and swivel angle by the analytic IK."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel_ik import ArmConfiguration, UnreachableError, inverse_kinematics

# initial_joint_positions of one value [0.0]: no joints given, use the tool pose.
NO_JOINTS = (0.0,)


def initial_configuration(
    model: RobotModel,
    joint_positions: Sequence[float],
    tool_position: Sequence[float],
    tool_rpy: Sequence[float],
    swivel: float,
    arm_configuration: Sequence[int],
) -> np.ndarray:
    """7 joint angles (rad): ``joint_positions`` if 7 are given, else the IK of the tool pose.

    The tool pose is the tip position (m, base frame), its roll-pitch-yaw (rad), the swivel
    angle (rad, Eq. 12) and the arm configuration signs GC2, GC4, GC6. ValueError says why a
    request cannot be met (wrong sizes, signs, an unreachable pose).
    """
    joints = [float(v) for v in joint_positions]
    if len(joints) == 7:
        return np.array(joints, dtype=float)
    if tuple(joints) != NO_JOINTS:
        raise ValueError(f"initial_joint_positions must have 7 values (or [0.0]), got {joints}")
    gc = [int(v) for v in arm_configuration]
    if len(gc) != 3 or any(v not in (-1, 1) for v in gc):
        raise ValueError(f"initial_arm_configuration must be three signs (+-1), got {gc}")
    if len(tool_position) != 3 or len(tool_rpy) != 3:
        raise ValueError("initial_tool_position and initial_tool_rpy need 3 values each")
    rotation = pin.rpy.rpyToMatrix(*[float(v) for v in tool_rpy])
    try:
        return inverse_kinematics(model, np.array(tool_position, dtype=float), rotation, swivel, ArmConfiguration(*gc))
    except UnreachableError as exc:
        raise ValueError(f"initial tool pose unreachable: {exc}") from exc
