"""Swivel (arm) angle of the 7-DoF arm: Eq. 12, its Jacobian, tangent and singularities.

B is the base origin, S, E, W the shoulder, elbow and wrist points (origins of joints 2,
4 and 6). The reference plane is B-S-W, the arm plane S-E-W (paper Fig. 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcm_surgery.core.geometry import cross, norm

# |BS x SW| / (|BS||SW|) and |SE x EW| / (|SE||EW|) below this: psi is undefined.
SINGULAR_SINE = 1e-3
BASE_ORIGIN = np.zeros(3)


@dataclass(frozen=True)
class SwivelState:
    """psi (rad) with the geometry needed by its Jacobian and by F_psi."""

    psi: float
    singular: bool
    axis: np.ndarray  # e_SW, unit shoulder-to-wrist
    tangent: np.ndarray  # t = e_SW x e_CE, the elbow's direction of increasing psi
    radius: float  # |p_CE|, elbow distance from the S-W line (m)
    jacobian_elbow: np.ndarray  # J_psiE (1x3): dpsi / dE
    jacobian_wrist: np.ndarray  # J_psiW (1x3): dpsi / dW


def swivel_angle(shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray, base: np.ndarray = BASE_ORIGIN) -> float:
    """Eq. 12 in its atan2 form: psi = atan2(u_SW . (n_ref x n_arm), n_ref . n_arm).

    n_ref = BS x SW, n_arm = SE x EW. Equal to the paper's sgn(...) acos(...) expression
    (docs/reference.md section 2) but without acos's infinite slope at 0 and pi.
    """
    bs, sw = shoulder - base, wrist - shoulder
    se, ew = elbow - shoulder, wrist - elbow
    n_ref = cross(bs, sw)
    n_arm = cross(se, ew)
    u_sw = sw / norm(sw)
    return math.atan2(float(u_sw @ cross(n_ref, n_arm)), float(n_ref @ n_arm))


def swivel_singular(shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray, base: np.ndarray = BASE_ORIGIN) -> bool:
    """Eq. 12 is undefined when the wrist is on the base axis (BS || SW) or the elbow is stretched."""
    bs, sw = shoulder - base, wrist - shoulder
    se, ew = elbow - shoulder, wrist - elbow

    def sine(a: np.ndarray, b: np.ndarray) -> float:
        return float(norm(cross(a, b)) / (norm(a) * norm(b)))

    return sine(bs, sw) < SINGULAR_SINE or sine(se, ew) < SINGULAR_SINE


def swivel_state(
    shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray, base: np.ndarray = BASE_ORIGIN
) -> SwivelState:
    """psi (Eq. 12), its singularity flag and the gradients of psi w.r.t. the elbow and wrist.

    From rpiRobotics/stereo-sew sew_conv.m (docs/reference.md section 2): with p_SE = E - S,
    p_SW = W - S, e_r = unit(BS), p_CE = -e_SW x (e_SW x p_SE), k_y = p_SW x e_r:
    J_psiE = (e_SW x e_CE)^T / |p_CE|,
    J_psiW = (e_SW . e_r) / |k_y| e_y^T - (e_SW . p_SE) / (|p_SW| |p_CE|) (e_SW x e_CE)^T.
    Computes the same psi and flag as ``swivel_angle`` and ``swivel_singular`` in one pass.
    """
    bs = shoulder - base
    p_se, p_sw, p_ew = elbow - shoulder, wrist - shoulder, wrist - elbow
    n_bs, n_sw = norm(bs), norm(p_sw)
    e_sw = p_sw / n_sw
    e_r = bs / n_bs
    n_ref, n_arm = cross(bs, p_sw), cross(p_se, p_ew)
    k_y = cross(p_sw, e_r)
    n_ky, n_narm = norm(k_y), norm(n_arm)
    singular = n_ky / n_sw < SINGULAR_SINE or n_narm / (norm(p_se) * norm(p_ew)) < SINGULAR_SINE
    p_ce = p_se - e_sw * float(e_sw @ p_se)  # = -e_SW x (e_SW x p_SE)
    radius = norm(p_ce)
    if radius < 1e-9 or n_ky < 1e-9:
        zero = np.zeros(3)
        return SwivelState(0.0, True, e_sw, zero, radius, zero, zero)
    tangent = cross(e_sw, p_ce / radius)
    j_elbow = tangent / radius
    j_wrist = float(e_sw @ e_r) / n_ky * (k_y / n_ky) - float(e_sw @ p_se) / (n_sw * radius) * tangent
    psi = math.atan2(float(e_sw @ cross(n_ref, n_arm)), float(n_ref @ n_arm))  # Eq. 12, atan2 form
    return SwivelState(psi, singular, e_sw, tangent, radius, j_elbow, j_wrist)


def swivel_jacobian(state: SwivelState, elbow_jacobian: np.ndarray, wrist_jacobian: np.ndarray) -> np.ndarray:
    """J_psi(q) = J_psiE J_E(q) + J_psiW J_W(q) (1x7, rad per rad): psi_dot = J_psi q_dot."""
    return state.jacobian_elbow @ elbow_jacobian + state.jacobian_wrist @ wrist_jacobian


def swivel_force_vector(force: float, state: SwivelState) -> np.ndarray:
    """F_psi of Eq. 14 as a 3-D force (N) at the elbow: F_psi_z along the elbow's tangent t.

    t is normal to the S-E-W plane (parallel, up to sign, to the elbow joint axis Z_e) and
    oriented so that a positive F_psi_z raises psi.
    """
    return force * state.tangent
