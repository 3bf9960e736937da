"""The controllers' rigid-body model (pinocchio) of the one robot description.

The URDF of ``rcm_surgery.description`` is the single source of kinematics, limits and
inertias; the MuJoCo plant is built from the same text (``rcm_surgery.sim.world``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from rcm_surgery.core.geometry import symmetric_from_upper
from rcm_surgery.core.validation import finite_array
from rcm_surgery.description import TOOL_TIP_FRAME, joint_limits, robot_description

# Swivel points (docs/reference.md section 2): shoulder S, elbow E and wrist W are the origins of
# joints 2, 4 and 6 (1-based, pinocchio joint indices; index 0 is the universe).
SHOULDER_JOINT, ELBOW_JOINT, WRIST_JOINT, FLANGE_JOINT = 2, 4, 6, 7


@dataclass
class RobotState:
    """Kinematic and dynamic quantities at one (q, q_dot), all in the base frame.

    ``jacobian`` is the 6x7 tool-tip Jacobian [linear; angular] (LOCAL_WORLD_ALIGNED:
    velocity of the tool-tip point, base axes). ``elbow_jacobian`` and ``wrist_jacobian``
    are the 3x7 point Jacobians of E and W.
    """

    q: np.ndarray
    dq: np.ndarray
    tip_position: np.ndarray
    tip_rotation: np.ndarray
    jacobian: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    elbow_jacobian: np.ndarray
    wrist_jacobian: np.ndarray
    mass_matrix: np.ndarray | None = None
    nonlinear_effects: np.ndarray | None = None  # C(q, q_dot) q_dot + g(q)
    mass_matrix_inverse: np.ndarray | None = None

    @property
    def tool_axis(self) -> np.ndarray:
        """Unit vector of the tool shaft, flange towards tip (z of ``tool_tip``)."""
        return self.tip_rotation[:, 2]

    @property
    def tip_twist(self) -> np.ndarray:
        """[v; omega] of the tool tip, base frame."""
        return self.jacobian @ self.dq


class RobotModel:
    """pinocchio model of the arm and tool built from the robot description."""

    def __init__(self, urdf_text: str | None = None) -> None:
        self.urdf_text = urdf_text if urdf_text is not None else robot_description()
        self.model = pin.buildModelFromXML(self.urdf_text)
        self.limits = joint_limits(self.urdf_text)
        if tuple(self.model.names[1:]) != self.limits.names:
            raise ValueError("pinocchio joint order differs from the description's")
        self.model.armature = self.limits.armature.copy()
        self.data = self.model.createData()
        self.tip_frame = self.model.getFrameId(TOOL_TIP_FRAME)
        self.nq = self.model.nq
        self._zero = np.zeros(self.nq)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.limits.names

    @cached_property
    def tool_length(self) -> float:
        """Flange-to-tip distance (m)."""
        return float(self.model.frames[self.tip_frame].placement.translation[2])

    @cached_property
    def segment_lengths(self) -> tuple[float, float, float, float]:
        """(d_bs, d_se, d_ew, d_wf): base-shoulder, shoulder-elbow, elbow-wrist, wrist-flange (m)."""
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, np.zeros(self.nq))
        z = [data.oMi[j].translation[2] for j in (SHOULDER_JOINT, ELBOW_JOINT, WRIST_JOINT, FLANGE_JOINT)]
        return (z[0], z[1] - z[0], z[2] - z[1], z[3] - z[2])

    def _check(self, q: object, dq: object | None) -> tuple[np.ndarray, np.ndarray]:
        q = finite_array(q, "q", (self.nq,))
        dq = np.zeros(self.nq) if dq is None else finite_array(dq, "dq", (self.nq,))
        return q, dq

    def compute(
        self,
        q: object,
        dq: object | None = None,
        dynamics: bool = True,
        inverse_inertia: bool = False,
        validate: bool = True,
    ) -> RobotState:
        """Forward kinematics, Jacobians, (``dynamics``) M(q) and C(q, q_dot) q_dot + g(q), (``inverse_inertia``) M^-1.

        ``validate=False``: q and q_dot are known to be 7 finite floats (checked once where they came in).
        """
        if validate or dq is None:
            q, dq = self._check(q, dq)
        model, data = self.model, self.data
        if dynamics:
            pin.computeAllTerms(model, data, q, dq)
        else:
            pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, self.tip_frame)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        tip = data.oMf[self.tip_frame]
        state = RobotState(
            q=q,
            dq=dq,
            tip_position=tip.translation.copy(),
            tip_rotation=tip.rotation.copy(),
            jacobian=pin.getFrameJacobian(model, data, self.tip_frame, lwa),
            shoulder=data.oMi[SHOULDER_JOINT].translation.copy(),
            elbow=data.oMi[ELBOW_JOINT].translation.copy(),
            wrist=data.oMi[WRIST_JOINT].translation.copy(),
            elbow_jacobian=pin.getJointJacobian(model, data, ELBOW_JOINT, lwa)[:3],
            wrist_jacobian=pin.getJointJacobian(model, data, WRIST_JOINT, lwa)[:3],
        )
        if dynamics:
            state.mass_matrix = symmetric_from_upper(data.M)  # crba fills the upper triangle
            state.nonlinear_effects = data.nle.copy()
        if inverse_inertia:
            pin.computeMinverse(model, data, q)
            state.mass_matrix_inverse = symmetric_from_upper(data.Minv)  # the upper triangle too
        return state

    def tip_pose(self, q: object) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of the tool tip in the base frame."""
        q, _ = self._check(q, None)
        pin.framesForwardKinematics(self.model, self.data, q)
        tip = self.data.oMf[self.tip_frame]
        return tip.translation.copy(), tip.rotation.copy()

    def frame_rotation(self, frame: str, q: object) -> np.ndarray:
        """Rotation (base frame) of the model frame named ``frame`` (a link or ``tool_tip``) at ``q``."""
        q, _ = self._check(q, None)
        index = self.model.getFrameId(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[index].rotation.copy(order="K")  # keep pinocchio's (Fortran) layout: same rounding

    def coriolis_gravity(self, q: object, dq: object, validate: bool = True) -> np.ndarray:
        """C_hat(q, q_dot) q_dot + g_hat(q), the driver's compensation term of Eq. 8."""
        if validate:
            q, dq = self._check(q, dq)
        return pin.rnea(self.model, self.data, q, dq, self._zero).copy()

    def flange_from_tip(self, tip_position: np.ndarray, tip_rotation: np.ndarray) -> np.ndarray:
        """Flange position for a tool-tip pose (the tool is a translation along z)."""
        return tip_position - tip_rotation[:, 2] * self.tool_length
