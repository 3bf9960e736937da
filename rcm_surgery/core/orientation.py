"""Tool orientation through the trocar (Eq. 5-6); the RCM error it keeps small is Eq. 16 (core.metrics)."""

from __future__ import annotations

import math

import numpy as np

from rcm_surgery.core.geometry import cross3, dot3, norm, norm3, scale3, skew
from rcm_surgery.core.validation import finite_array, rotation_matrix

# Below this |u x u_d| the two directions are treated as parallel (no rotation).
PARALLEL_TOLERANCE = 1e-12
# Below this distance between the desired tip and the trocar the desired direction is undefined.
MIN_TROCAR_DISTANCE_M = 1e-6


def tool_alignment_rotation(u: np.ndarray, u_d: np.ndarray) -> np.ndarray:
    """Eq. 5-6 (corrected): the minimal rotation taking the tool direction u onto u_d.

    Gamma = [(u x u_d)/|u x u_d|]x (Eq. 5; the printed paper has u_d x u, which rotates
    u_d onto u, docs/reference.md section 7), theta = atan2(|u x u_d|, u . u_d), and
    I + Gamma sin(theta) + 2 Gamma^2 sin^2(theta/2) (the bracket of Eq. 6). For
    theta = pi any axis perpendicular to u is minimal; one is chosen deterministically.
    """
    # Plain float triples: this runs every control cycle (geometry's *3 helpers).
    u = u.tolist() if isinstance(u, np.ndarray) else list(u)
    u_d = u_d.tolist() if isinstance(u_d, np.ndarray) else list(u_d)
    u, u_d = scale3(u, 1.0 / norm3(u)), scale3(u_d, 1.0 / norm3(u_d))
    axis = cross3(u, u_d)
    sin_theta = norm3(axis)
    cos_theta = dot3(u, u_d)
    if sin_theta < PARALLEL_TOLERANCE:
        if cos_theta > 0.0:
            return np.eye(3)
        smallest = min(range(3), key=lambda i: abs(u[i]))
        axis = cross3(u, tuple(float(i == smallest) for i in range(3)))
        axis = scale3(axis, 1.0 / norm3(axis))
        sin_theta = 0.0
    else:
        axis = scale3(axis, 1.0 / sin_theta)
    theta = math.atan2(sin_theta, cos_theta)
    gamma = skew(axis)
    return np.eye(3) + gamma * math.sin(theta) + 2.0 * (gamma @ gamma) * math.sin(theta / 2.0) ** 2


def desired_tool_rotation(rotation: object, desired_tip: object, trocar: object, validate: bool = True) -> np.ndarray:
    """Eq. 6: R_d = (I + Gamma sin theta + 2 Gamma^2 sin^2(theta/2)) R.

    ``rotation`` is the reference tool rotation R (its z axis is the tool direction u),
    u_d = X_Pd - P_t. The result's z axis is u_d / |u_d|, so the desired tool axis passes
    through the trocar, and R_d R^T is the smallest rotation doing so. ``validate=False`` in the
    control cycle, whose rotation and points come from the generator itself.
    """
    if validate:
        rotation = rotation_matrix(rotation, "rotation")
        desired_tip = finite_array(desired_tip, "desired_tip", (3,))
        trocar = finite_array(trocar, "trocar", (3,))
    u_d = desired_tip - trocar
    if norm(u_d) < MIN_TROCAR_DISTANCE_M:
        raise ValueError("desired_tip coincides with the trocar: the tool direction is undefined")
    return tool_alignment_rotation(rotation[:, 2], u_d) @ rotation
