"""Cartesian compliance law of the surgical task (Eq. 9-10)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.validation import finite_array, non_negative_array, rotation_matrix

# The paper's gains (Sec. 5): K_x in N/m and N m/rad, D_x in N s/m and N m s/rad.
PAPER_STIFFNESS = (3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0)
PAPER_DAMPING = (30.0, 30.0, 30.0, 3.5, 3.5, 3.5)


def pose_error(
    desired_position: np.ndarray, desired_rotation: np.ndarray, position: np.ndarray, rotation: np.ndarray
) -> np.ndarray:
    """X_e = X_d - X(q) with a proper orientation error: [p_d - p; log(R_d R^T)] in the base frame.

    The rotational part is the angle-axis vector (rad) of the rotation taking R onto R_d.
    """
    return np.concatenate((desired_position - position, pin.log3(desired_rotation @ rotation.T)))


def cartesian_compliance_torque(
    jacobian: object, pose_err: object, twist: object, stiffness: object, damping: object, validate: bool = True
) -> np.ndarray:
    """Eq. 9-10: tau_T = J^T F_T with F_T = (dP/dX)^T - D_x X_dot = K_x X_e - D_x X_dot.

    P(X_e) = 1/2 X_e^T K_x X_e (Eq. 10). ``stiffness`` and ``damping`` are the diagonals of
    K_x (N/m, N m/rad) and D_x (N s/m, N m s/rad); ``twist`` is X_dot = J q_dot = [v; omega].
    ``validate=False`` in the control cycle, whose inputs were checked where they came in.
    """
    if validate:
        jacobian = finite_array(jacobian, "jacobian", (6, 7))
        pose_err = finite_array(pose_err, "pose_err", (6,))
        twist = finite_array(twist, "twist", (6,))
        stiffness = finite_array(stiffness, "stiffness", (6,))
        damping = finite_array(damping, "damping", (6,))
    return jacobian.T @ (stiffness * pose_err - damping * twist)


class CartesianImpedanceController:
    """The impedance_controller node's core: Eq. 9-10 on the pinocchio model."""

    def __init__(self, model: RobotModel, stiffness: object, damping: object) -> None:
        self.model = model
        self.set_gains(stiffness, damping)

    def set_gains(self, stiffness: object, damping: object) -> None:
        """K_x and D_x diagonals; both validated before either changes."""
        k = non_negative_array(stiffness, "stiffness", 6)
        d = non_negative_array(damping, "damping", 6)
        self.stiffness, self.damping = k, d

    def step(
        self, q: object, dq: object, desired_position: object, desired_rotation: object, validate: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """(tau_T, X_e) for the state (q, q_dot) and the desired tool-tip pose.

        ``validate=False``: the node already checked the inputs (finite state, a unit quaternion)."""
        if validate:
            desired_position = finite_array(desired_position, "desired_position", (3,))
            desired_rotation = rotation_matrix(desired_rotation, "desired_rotation")
        state = self.model.compute(q, dq, dynamics=False, validate=validate)
        x_e = pose_error(desired_position, desired_rotation, state.tip_position, state.tip_rotation)
        torque = cartesian_compliance_torque(
            state.jacobian, x_e, state.tip_twist, self.stiffness, self.damping, validate=False
        )
        return torque, x_e
