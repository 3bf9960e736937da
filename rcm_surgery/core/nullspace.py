"""Dynamically consistent null-space compliance in swivel coordinates (Eq. 11, 13, 14)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcm_surgery.core.validation import finite_array, finite_scalar

# Smallest eigenvalue of J M^-1 J^T below which the damped inverse is used (Khatib 1987;
# docs/reference.md section 4). Units of 1/kg; the LWR's operational inverse inertia is ~1e-1..1e1.
SINGULAR_EIGENVALUE = 1e-4
DAMPING_EIGENVALUE = 1e-2


@dataclass(frozen=True)
class Projection:
    """Result of Eq. 11: N, J_M^+, Lambda and whether the damped inverse was used."""

    projector: np.ndarray
    pseudo_inverse: np.ndarray
    task_inertia: np.ndarray
    damped: bool


_EYE7 = np.eye(7)


def inertia_weighted_projector(jacobian: object, mass_matrix_inverse: object, validate: bool = True) -> Projection:
    """Eq. 11: N = I - J^T (J_M^+)^T with J_M^+ = M^-1 J^T (J M^-1 J^T)^-1 (W = M).

    Lambda = (J M^-1 J^T)^-1. Near a singularity (smallest eigenvalue of J M^-1 J^T below
    ``SINGULAR_EIGENVALUE``) each eigenvalue s is inverted as s / (s^2 + lambda^2), the
    damped fallback; N is then only approximately a projector. ``validate=False`` in the
    control cycle (the arrays come from the robot model).
    """
    jacobian, m_inv = jacobian, mass_matrix_inverse
    if validate:
        jacobian = finite_array(jacobian, "jacobian", (6, 7))
        m_inv = finite_array(mass_matrix_inverse, "mass_matrix_inverse", (7, 7))
    m_inv_jt = m_inv @ jacobian.T
    lambda_inv = jacobian @ m_inv_jt
    eigenvalues, vectors = np.linalg.eigh(0.5 * (lambda_inv + lambda_inv.T))
    damped = bool(eigenvalues[0] < SINGULAR_EIGENVALUE)
    inverse = eigenvalues / (eigenvalues**2 + DAMPING_EIGENVALUE**2) if damped else 1.0 / eigenvalues
    task_inertia = (vectors * inverse) @ vectors.T
    pseudo_inverse = m_inv_jt @ task_inertia
    projector = _EYE7 - jacobian.T @ pseudo_inverse.T
    return Projection(projector, pseudo_inverse, task_inertia, damped)


def nullspace_torque(projector: np.ndarray, secondary_torque: np.ndarray) -> np.ndarray:
    """Eq. 11: tau_N = N tau_s."""
    return projector @ secondary_torque


def swivel_virtual_force(
    psi: float, psi_dot: float, psi_min: float, psi_max: float, stiffness: float, damping: float, validate: bool = True
) -> float:
    """Eq. 14: F_psi_z, a spring-damper acting only outside [psi_min, psi_max].

    F = k_psi (psi_min - psi) - d_psi psi_dot below psi_min, k_psi (psi_max - psi) -
    d_psi psi_dot above psi_max, 0 in between. ``stiffness`` k_psi in N/rad, ``damping``
    d_psi in N s/rad; a positive F raises psi.
    """
    if validate:
        psi = finite_scalar(psi, "psi")
        psi_dot = finite_scalar(psi_dot, "psi_dot")
        if psi_min >= psi_max:
            raise ValueError(f"psi_min ({psi_min}) must be below psi_max ({psi_max})")
    if psi <= psi_min:
        return stiffness * (psi_min - psi) - damping * psi_dot
    if psi >= psi_max:
        return stiffness * (psi_max - psi) - damping * psi_dot
    return 0.0


def secondary_task_torque(
    elbow_jacobian: object, swivel_force: object, external_torque: object, validate: bool = True
) -> np.ndarray:
    """Eq. 13: tau_s = [(J_e^T F_psi)^T 0 0 0]^T - tau_ext_hat.

    ``elbow_jacobian`` is the 3x7 point Jacobian of the elbow (its columns 4-7 are zero,
    so J^T F equals the paper's 4-joint J_e^T F padded with zeros); ``swivel_force`` is
    the 3-D F_psi (N) at the elbow; ``external_torque`` is tau_ext_hat in the convention
    of Eq. 7 (the torque the contact takes away from the joints).
    """
    if not validate:
        return elbow_jacobian.T @ swivel_force - external_torque
    j_e = finite_array(elbow_jacobian, "elbow_jacobian", (3, 7))
    force = finite_array(swivel_force, "swivel_force", (3,))
    tau_ext = finite_array(external_torque, "external_torque", (7,))
    return j_e.T @ force - tau_ext
