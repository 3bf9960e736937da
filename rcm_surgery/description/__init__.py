"""The one robot description: the LWR 4+ with its tool (URDF), read by pinocchio and MuJoCo alike.

``robot_description`` returns the URDF text (optionally with another tool length) and
``joint_limits`` the revolute joints with their limits and armature. Nothing else in the
package reads the file (docs/architecture.md, "One source of truth").
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib.resources import files

import numpy as np

DESCRIPTION_PATH = files("rcm_surgery.description") / "lwr4plus_tool.urdf"
TOOL_TIP_FRAME = "tool_tip"
TOOL_TIP_JOINT = "tool_tip_joint"
TOOL_LINK = "tool_link"
# <rcm_surgery_armature joint="..." value="..."/>: rotor inertia (kg m^2) of each joint, used
# by both models (URDF has no element for it).
ARMATURE_TAG = "rcm_surgery_armature"


def robot_description(tool_length_m: float | None = None) -> str:
    """URDF text of the LWR 4+ with its tool, optionally with another tool length (m).

    The tool is a uniform shaft: changing its length moves the ``tool_tip`` frame and
    rescales the shaft's geometry and inertia consistently.
    """
    text = DESCRIPTION_PATH.read_text()
    if tool_length_m is None:
        return text
    length = float(tool_length_m)
    if not math.isfinite(length) or not 0.05 <= length <= 1.0:
        raise ValueError(f"tool_length_m must be within [0.05, 1.0] m, got {tool_length_m!r}")
    root = ET.fromstring(text)
    joint = root.find(f"joint[@name='{TOOL_TIP_JOINT}']")
    link = root.find(f"link[@name='{TOOL_LINK}']")
    if joint is None or link is None:
        raise ValueError("robot description lacks the tool joint or link")
    joint.find("origin").set("xyz", f"0 0 {length!r}")
    mass = float(link.find("inertial/mass").get("value"))
    cylinder = link.find("collision/geometry/cylinder")
    radius = float(cylinder.get("radius"))
    cylinder.set("length", repr(length))
    link.find("collision/origin").set("xyz", f"0 0 {length / 2!r}")
    link.find("inertial/origin").set("xyz", f"0 0 {length / 2!r}")
    inertia = link.find("inertial/inertia")
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    inertia.set("ixx", repr(transverse))
    inertia.set("iyy", repr(transverse))
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits from the description: position (rad), velocity (rad/s), effort (N m)."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    armature: np.ndarray


def armature_values(urdf_text: str) -> dict[str, float]:
    """Joint name -> armature (kg m^2) of the description's ``rcm_surgery_armature`` elements."""
    return {e.get("joint"): float(e.get("value")) for e in ET.fromstring(urdf_text).findall(ARMATURE_TAG)}


def joint_limits(urdf_text: str) -> JointLimits:
    """Read the revolute joints, in chain order, with their limits and armature."""
    root = ET.fromstring(urdf_text)
    armature = armature_values(urdf_text)
    joints = [j for j in root.findall("joint") if j.get("type") == "revolute"]
    limits = [j.find("limit") for j in joints]
    names = tuple(j.get("name") for j in joints)
    return JointLimits(
        names=names,
        lower=np.array([float(x.get("lower")) for x in limits]),
        upper=np.array([float(x.get("upper")) for x in limits]),
        velocity=np.array([float(x.get("velocity")) for x in limits]),
        effort=np.array([float(x.get("effort")) for x in limits]),
        armature=np.array([armature.get(n, 0.0) for n in names]),
    )
