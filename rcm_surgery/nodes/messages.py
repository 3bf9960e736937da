"""Conversions between ROS messages and the core's numpy types."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState


def joint_arrays(msg: JointState, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(q, q_dot) of a state message, checked against the expected joint names."""
    if list(msg.name) != names or len(msg.position) != 7 or len(msg.velocity) != 7:
        raise ValueError(f"joint state must carry position and velocity of {names}")
    return np.array(msg.position, dtype=float), np.array(msg.velocity, dtype=float)


def pose_arrays(pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation matrix) of a Pose; rejects a non-unit or non-finite quaternion."""
    p, o = pose.position, pose.orientation
    quat = np.array([o.x, o.y, o.z, o.w])
    position = np.array([p.x, p.y, p.z])
    if not (np.all(np.isfinite(quat)) and np.all(np.isfinite(position))) or abs(np.linalg.norm(quat) - 1.0) > 1e-6:
        raise ValueError("pose must be finite with a unit quaternion")
    return position, pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()


def fill_pose(msg: PoseStamped, position: np.ndarray, rotation: np.ndarray) -> None:
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = position.tolist()
    o.x, o.y, o.z, o.w = pin.Quaternion(rotation).coeffs().tolist()


def path_message(points: np.ndarray, stamp: Time, frame_id: str) -> Path:
    """A nav_msgs/Path through ``points`` (n, 3), identity orientations."""
    path = Path()
    path.header.frame_id, path.header.stamp = frame_id, stamp
    for point in points:
        pose = PoseStamped()
        pose.header = path.header
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in point)
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    return path


def all_finite(values) -> bool:
    return all(math.isfinite(v) for v in values)
