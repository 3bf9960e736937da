"""Analytic inverse kinematics of the LWR 4+ parameterised by the swivel angle.

Shimizu et al., "Analytical inverse kinematic computation for 7-DOF redundant
manipulators with joint limits", IEEE T-RO 24(5), 2008, specialised to the LWR's DH
(docs/reference.md section 3). For a flange pose, the shoulder and wrist rotations are affine
in (sin psi, cos psi):

    R_03(psi) = A_s sin psi + B_s cos psi + C_s,   R_47(psi) = A_w sin psi + B_w cos psi + C_w,

and every joint angle is an atan2 or acos of entries of these matrices. Angles here are
in the paper's psi convention (Eq. 12); Shimizu's own angle differs by ``offset``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcm_surgery.core.robot_model import RobotModel, RobotState
from rcm_surgery.core.validation import finite_array, finite_scalar, rotation_matrix


class UnreachableError(ValueError):
    """The pose cannot be reached by the arm (wrist distance outside the elbow's range)."""


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_RX_PLUS = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # Rx(pi/2)
_RX_MINUS_TWICE = np.diag([1.0, -1.0, -1.0])  # Rx(-pi/2) Rx(-pi/2)


def _sign(value: float) -> int:
    return 1 if value >= 0.0 else -1


@dataclass(frozen=True)
class ArmConfiguration:
    """Shimizu's global configuration parameters GC2, GC4, GC6 (signs of q2, q4, q6)."""

    gc2: int
    gc4: int
    gc6: int

    @classmethod
    def of(cls, q: np.ndarray) -> ArmConfiguration:
        return cls(_sign(q[1]), _sign(q[3]), _sign(q[5]))

    @classmethod
    def every(cls) -> tuple[ArmConfiguration, ...]:
        """All eight sign combinations."""
        return tuple(cls(a, b, c) for a in (1, -1) for b in (1, -1) for c in (1, -1))


# Entries of R_03 (M) and R_47 (N) that the joint formulas use, as rows of the coefficient
# table: M01, M11, M20, M21, M22, N02, N12, N20, N21, N22.
_TABLE_ENTRIES = (
    (0, 0, 1),
    (0, 1, 1),
    (0, 2, 0),
    (0, 2, 1),
    (0, 2, 2),
    (1, 0, 2),
    (1, 1, 2),
    (1, 2, 0),
    (1, 2, 1),
    (1, 2, 2),
)
_SHOULDER_ROW, _SHOULDER_COLUMN = (np.array(ix) for ix in zip(*[e[1:] for e in _TABLE_ENTRIES if e[0] == 0]))
_WRIST_ROW, _WRIST_COLUMN = (np.array(ix) for ix in zip(*[e[1:] for e in _TABLE_ENTRIES if e[0] == 1]))
_M01, _M11, _M20, _M21, _M22, _N02, _N12, _N20, _N21, _N22 = range(10)


@dataclass(frozen=True)
class SwivelParameterization:
    """Shimizu's coefficients for one flange pose and arm configuration.

    ``shoulder[i]`` and ``wrist[i]`` are (A, B, C) for i = 0, 1, 2:
    R_03 = A_s sin psi + B_s cos psi + C_s and R_47 = A_w sin psi + B_w cos psi + C_w.
    ``table`` holds (a, b, c) of the ten entries the joint formulas read.
    """

    shoulder: np.ndarray  # (3, 3, 3)
    wrist: np.ndarray  # (3, 3, 3)
    table: np.ndarray  # (10, 3)
    q4: float
    config: ArmConfiguration
    offset: float  # psi_paper = wrap(psi_shimizu + offset)

    def rotations(self, psi_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(R_03, R_47) at Shimizu angle ``psi_s``."""
        basis = np.array([math.sin(psi_s), math.cos(psi_s), 1.0])
        return np.tensordot(basis, self.shoulder, 1), np.tensordot(basis, self.wrist, 1)

    def joint_rows(self, psi_s: np.ndarray) -> np.ndarray:
        """Joint angles as a (7, k) array for a 1-D array of Shimizu angles ``psi_s``."""
        e = self.table @ np.stack((np.sin(psi_s), np.cos(psi_s), np.ones_like(psi_s)))
        g2, g6 = self.config.gc2, self.config.gc6
        # atan2 forms of q2 and q6 keep full precision near 0 and pi (acos does not).
        return np.stack(
            (
                np.arctan2(g2 * e[_M11], g2 * e[_M01]),
                g2 * np.arctan2(np.hypot(e[_M20], e[_M22]), -e[_M21]),
                np.arctan2(-g2 * e[_M22], g2 * e[_M20]),
                np.full_like(psi_s, self.q4),
                np.arctan2(-g6 * e[_N12], -g6 * e[_N02]),
                g6 * np.arctan2(np.hypot(e[_N20], e[_N21]), e[_N22]),
                np.arctan2(-g6 * e[_N21], g6 * e[_N20]),
            )
        )

    def joints_shimizu(self, psi_s: np.ndarray | float) -> np.ndarray:
        """Joint angles (..., 7) for Shimizu swivel angles ``psi_s``."""
        psi_s = np.asarray(psi_s, dtype=float)
        return self.joint_rows(psi_s.reshape(-1)).T.reshape((*psi_s.shape, 7))

    def to_shimizu(self, psi: np.ndarray | float) -> np.ndarray:
        """Shimizu's angle for the paper's psi."""
        return wrap_angle(np.asarray(psi, dtype=float) - self.offset)

    def joints(self, psi: np.ndarray | float) -> np.ndarray:
        """Joint angles for the paper's swivel angle(s) ``psi``."""
        return self.joints_shimizu(self.to_shimizu(psi))


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def swivel_parameterization(
    model: RobotModel, flange_position: object, flange_rotation: object, config: ArmConfiguration
) -> SwivelParameterization:
    """Shimizu's A, B, C matrices for a flange pose (docs/reference.md section 3).

    Raises UnreachableError when the shoulder-wrist distance is outside the range the
    elbow can span (then no swivel angle reaches the pose).
    """
    p07 = finite_array(flange_position, "flange_position", (3,))
    r07 = rotation_matrix(flange_rotation, "flange_rotation")
    return _parameterization(model, p07, r07, config)


def state_parameterization(model: RobotModel, state: RobotState) -> SwivelParameterization:
    """``swivel_parameterization`` of the pose and arm configuration of a computed state."""
    flange = model.flange_from_tip(state.tip_position, state.tip_rotation)
    return _parameterization(model, flange, state.tip_rotation, ArmConfiguration.of(state.q))


def _parameterization(
    model: RobotModel, p07: np.ndarray, r07: np.ndarray, config: ArmConfiguration
) -> SwivelParameterization:
    d_bs, d_se, d_ew, d_wf = model.segment_lengths
    x_sw = p07 - r07[:, 2] * d_wf
    x_sw[2] -= d_bs
    dist = math.sqrt(float(x_sw @ x_sw))
    cos_q4 = (dist**2 - d_se**2 - d_ew**2) / (2.0 * d_se * d_ew)
    if not -1.0 <= cos_q4 <= 1.0 or dist < 1e-9:
        raise UnreachableError(
            f"shoulder-wrist distance {dist:.4f} m outside [{abs(d_se - d_ew):.4f}, {d_se + d_ew:.4f}] m"
        )
    q4 = config.gc4 * math.acos(cos_q4)
    q1o = math.atan2(-x_sw[1], -x_sw[0])
    cos_elbow = min(1.0, max(-1.0, (dist**2 + d_se**2 - d_ew**2) / (2.0 * d_se * dist)))
    q2o = math.atan2(math.hypot(x_sw[0], x_sw[1]), x_sw[2]) + _sign(q4) * math.acos(cos_elbow)
    r03o = _rz(q1o) @ _RX_PLUS @ _rz(q2o) @ _RX_MINUS_TWICE  # R_03(q1o, q2o, q3 = 0)
    r34 = _rz(q4) @ _RX_PLUS
    u = x_sw / dist
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    c_s = np.outer(u, u @ r03o)  # u u^T R_03o
    shoulder = np.array((k @ r03o, r03o - c_s, c_s))  # A_s, B_s = -K^2 R_03o, C_s (I + K^2 = u u^T)
    wrist = r34.T @ shoulder.transpose(0, 2, 1) @ r07  # A_w = R_34^T A_s^T R_07, ...
    table = np.concatenate(
        (shoulder[:, _SHOULDER_ROW, _SHOULDER_COLUMN], wrist[:, _WRIST_ROW, _WRIST_COLUMN]), axis=1
    ).T
    # For the LWR the q3 = 0 plane is the B-S-W reference plane of Eq. 12, with the elbow
    # on the opposite side when q4 > 0 (docs/reference.md section 3).
    offset = math.pi if q4 > 0.0 else 0.0
    return SwivelParameterization(shoulder, wrist, table, q4, config, offset)


def tip_parameterization(
    model: RobotModel, tip_position: object, tip_rotation: object, config: ArmConfiguration
) -> SwivelParameterization:
    """``swivel_parameterization`` for a tool-tip pose."""
    tip_position = finite_array(tip_position, "tip_position", (3,))
    tip_rotation = rotation_matrix(tip_rotation, "tip_rotation")
    return _parameterization(model, model.flange_from_tip(tip_position, tip_rotation), tip_rotation, config)


def inverse_kinematics(
    model: RobotModel, tip_position: object, tip_rotation: object, psi: float, config: ArmConfiguration
) -> np.ndarray:
    """Joint angles placing the tool tip at the pose with swivel angle ``psi`` (paper convention).

    The result ignores joint limits; check it with ``within_limits`` or choose psi from
    ``feasible_swivel_intervals``.
    """
    psi = finite_scalar(psi, "psi")
    return tip_parameterization(model, tip_position, tip_rotation, config).joints(psi)
