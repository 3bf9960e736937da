"""Torque composition of the robot controller (Eq. 8) and the safe joint hold."""

from __future__ import annotations

import numpy as np


def control_torque(
    task_torque: np.ndarray,
    nullspace_torque: np.ndarray,
    coriolis_gravity: np.ndarray,
    external_torque: np.ndarray,
    torque_limit: np.ndarray,
) -> tuple[np.ndarray, bool]:
    """Eq. 8: tau_c = tau_T + tau_N + C_hat q_dot + g_hat + tau_ext_hat, saturated per joint.

    Returns (tau_c, saturated). With tau_ext_hat in the convention of Eq. 7 (the torque the
    contact takes away), adding it cancels the contact for the task; tau_N (Eq. 11, 13)
    re-injects its null-space part.
    """
    return saturate(task_torque + nullspace_torque + coriolis_gravity + external_torque, torque_limit)


def saturate(torque: np.ndarray, torque_limit: np.ndarray) -> tuple[np.ndarray, bool]:
    """(torque clipped to +-torque_limit per joint, whether any joint was clipped)."""
    clipped = np.clip(torque, -torque_limit, torque_limit)
    return clipped, bool(np.any(clipped != torque))


def manual_torque(coriolis_gravity: np.ndarray, dq: np.ndarray, damping: np.ndarray) -> np.ndarray:
    """Manual (hand-guiding) mode of paper Sec. 3: tau_c = C_hat q_dot + g_hat, minus optional joint damping."""
    return coriolis_gravity - damping * dq


def joint_hold_torque(
    q: np.ndarray,
    dq: np.ndarray,
    q_hold: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
    coriolis_gravity: np.ndarray,
) -> np.ndarray:
    """Safe hold: joint-space spring-damper to ``q_hold`` on top of C_hat q_dot + g_hat."""
    return coriolis_gravity + stiffness * (q_hold - q) - damping * dq
