"""Swivel (arm) angle of the 7-DoF arm: Eq. 12, its Jacobian, tangent and singularities.

B is the base origin, S, E, W the shoulder, elbow and wrist points (origins of joints 2,
4 and 6). The reference plane is B-S-W, the arm plane S-E-W (paper Fig. 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcm_surgery.core.geometry import cross, cross3, dot3, norm, norm3, scale3, sub3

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
    # Plain float triples: this runs every control cycle (geometry's *3 helpers).
    s, e, w = shoulder.tolist(), elbow.tolist(), wrist.tolist()
    bs = sub3(s, base.tolist())
    p_se, p_sw, p_ew = sub3(e, s), sub3(w, s), sub3(w, e)
    n_bs, n_sw = norm3(bs), norm3(p_sw)
    e_sw = scale3(p_sw, 1.0 / n_sw)
    e_r = scale3(bs, 1.0 / n_bs)
    n_ref, n_arm = cross3(bs, p_sw), cross3(p_se, p_ew)
    k_y = cross3(p_sw, e_r)
    n_ky, n_narm = norm3(k_y), norm3(n_arm)
    singular = n_ky / n_sw < SINGULAR_SINE or n_narm / (norm3(p_se) * norm3(p_ew)) < SINGULAR_SINE
    along = dot3(e_sw, p_se)
    p_ce = sub3(p_se, scale3(e_sw, along))  # = -e_SW x (e_SW x p_SE)
    radius = norm3(p_ce)
    if radius < 1e-9 or n_ky < 1e-9:
        zero = np.zeros(3)
        return SwivelState(0.0, True, np.array(e_sw), zero, radius, zero, zero)
    tangent = cross3(e_sw, scale3(p_ce, 1.0 / radius))
    j_elbow = scale3(tangent, 1.0 / radius)
    a, b = dot3(e_sw, e_r) / n_ky / n_ky, along / (n_sw * radius)
    j_wrist = (a * k_y[0] - b * tangent[0], a * k_y[1] - b * tangent[1], a * k_y[2] - b * tangent[2])
    psi = math.atan2(dot3(e_sw, cross3(n_ref, n_arm)), dot3(n_ref, n_arm))  # Eq. 12, atan2 form
    return SwivelState(psi, singular, np.array(e_sw), np.array(tangent), radius, np.array(j_elbow), np.array(j_wrist))


def swivel_jacobian(state: SwivelState, elbow_jacobian: np.ndarray, wrist_jacobian: np.ndarray) -> np.ndarray:
    """J_psi(q) = J_psiE J_E(q) + J_psiW J_W(q) (1x7, rad per rad): psi_dot = J_psi q_dot."""
    return state.jacobian_elbow @ elbow_jacobian + state.jacobian_wrist @ wrist_jacobian


def swivel_force_vector(force: float, state: SwivelState) -> np.ndarray:
    """F_psi of Eq. 14 as a 3-D force (N) at the elbow: F_psi_z along the elbow's tangent t.

    t is normal to the S-E-W plane (parallel, up to sign, to the elbow joint axis Z_e) and
    oriented so that a positive F_psi_z raises psi.
    """
    return force * state.tangent
