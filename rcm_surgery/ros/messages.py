"""Conversions between ROS messages and the core's numpy types: stamps, joints, poses, paths,
wrenches, images and diagnostics. The per-cycle messages also travel as raw CDR (``ros.cdr``).
"""

from __future__ import annotations

import array
import math
from collections.abc import Iterable

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseStamped, Wrench
from nav_msgs.msg import Path
from sensor_msgs.msg import Image, JointState

# Diagnostic levels by the ROS-free names the simulator's statistics use (sim.fri).
LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}
IMAGE_ENCODINGS = {"rgb8": 3, "bgr8": 3, "mono8": 1}


def stamp_ns(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_stamp(ns: int) -> Time:
    """builtin_interfaces/Time of nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def all_finite(values: Iterable[float]) -> bool:
    return all(math.isfinite(v) for v in values)


def joint_arrays(msg: JointState, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(q, q_dot) of a state message, checked against the expected joint names."""
    if list(msg.name) != names or len(msg.position) != 7 or len(msg.velocity) != 7:
        raise ValueError(f"joint state must carry position and velocity of {names}")
    return np.array(msg.position, dtype=float), np.array(msg.velocity, dtype=float)


def quaternion_matrix(xyzw: Iterable[float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w); rejects a non-unit or non-finite one."""
    quat = np.asarray(list(xyzw), dtype=float)
    if not np.all(np.isfinite(quat)) or abs(np.linalg.norm(quat) - 1.0) > 1e-6:
        raise ValueError("pose must be finite with a unit quaternion")
    return pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()


def matrix_quaternion(rotation: np.ndarray) -> list[float]:
    """(x, y, z, w) of a rotation matrix."""
    return pin.Quaternion(rotation).coeffs().tolist()


def pose_arrays(pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation matrix) of a Pose; rejects a non-unit or non-finite quaternion."""
    p, o = pose.position, pose.orientation
    position = np.array([p.x, p.y, p.z])
    if not np.all(np.isfinite(position)):
        raise ValueError("pose must be finite with a unit quaternion")
    return position, quaternion_matrix((o.x, o.y, o.z, o.w))


def fill_pose(msg: PoseStamped, position: np.ndarray, rotation: np.ndarray) -> None:
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = position.tolist()
    o.x, o.y, o.z, o.w = matrix_quaternion(rotation)


def fill_wrench(wrench: Wrench, force: np.ndarray, torque: np.ndarray | None = None) -> None:
    """Set a Wrench's force and torque (N, N m) from 3-vectors (torque zero if not given)."""
    wrench.force.x, wrench.force.y, wrench.force.z = (float(v) for v in force)
    t = (0.0, 0.0, 0.0) if torque is None else (float(v) for v in torque)
    wrench.torque.x, wrench.torque.y, wrench.torque.z = t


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


def path_points(path: Path) -> np.ndarray:
    """(n, 3) positions of a Path's poses."""
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses]).reshape(-1, 3)


def image_pixels(msg: Image) -> np.ndarray:
    """The pixels of an rgb8, bgr8 or mono8 image as (h, w, 3) RGB or (h, w), without copying rgb8 data.

    Raises ValueError for other encodings or inconsistent sizes.
    """
    channels = IMAGE_ENCODINGS.get(msg.encoding)
    if channels is None:
        raise ValueError(f"unsupported image encoding {msg.encoding!r} (expected one of {sorted(IMAGE_ENCODINGS)})")
    if msg.step < msg.width * channels or len(msg.data) < msg.step * msg.height:
        raise ValueError(f"image data of {len(msg.data)} bytes does not hold {msg.width}x{msg.height} {msg.encoding}")
    rows = np.frombuffer(msg.data, dtype=np.uint8, count=msg.step * msg.height).reshape(msg.height, msg.step)
    pixels = rows[:, : msg.width * channels]
    if channels == 1:
        return pixels
    pixels = pixels.reshape(msg.height, msg.width, 3)
    return pixels[:, :, ::-1] if msg.encoding == "bgr8" else pixels


def image_message(pixels: np.ndarray, stamp: Time, frame_id: str) -> Image:
    """A sensor_msgs/Image (rgb8) of (h, w, 3) uint8 pixels."""
    height, width = pixels.shape[:2]
    image = Image(height=height, width=width, encoding="rgb8", is_bigendian=0, step=width * 3)
    image.header.stamp, image.header.frame_id = stamp, frame_id
    data = array.array("B")
    data.frombytes(np.ascontiguousarray(pixels, dtype=np.uint8).tobytes())
    image.data = data
    return image


def diagnostic_status(
    name: str, level: str, message: str, hardware_id: str, values: Iterable[tuple[str, object]] = ()
) -> DiagnosticStatus:
    """A DiagnosticStatus; ``level`` is "ok", "warn" or "error", values are (key, value) pairs."""
    status = DiagnosticStatus(name=name, level=LEVELS[level], message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=key, value=str(value)) for key, value in values]
    return status


def diagnostic_array(stamp: Time, statuses: Iterable[DiagnosticStatus]) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg
