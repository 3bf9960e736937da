"""Eq. 9-10: Cartesian compliance law."""

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_configurations
from rcm_surgery.core.impedance import cartesian_compliance_torque, pose_error

K = np.array([3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0])
D = np.array([30.0, 30.0, 30.0, 3.5, 3.5, 3.5])


def test_orientation_error_is_angle_axis_of_rd_rt():
    rng = np.random.default_rng(1)
    rotation = pin.exp3(rng.normal(size=3))
    rotvec = rng.normal(size=3)
    rotvec *= 0.8 / np.linalg.norm(rotvec)
    desired = pin.exp3(rotvec) @ rotation
    error = pose_error(np.zeros(3), desired, np.zeros(3), rotation)
    np.testing.assert_allclose(error[3:], rotvec, atol=1e-12)
    np.testing.assert_allclose(error[:3], 0.0)


def test_torque_is_gradient_of_potential_plus_damping(robot):
    """tau_T = J^T (K X_e - D X_dot): its virtual work matches the potential's decrease."""
    for q in random_configurations(robot, 50, seed=4, margin=0.2):
        dq = np.random.default_rng(0).normal(size=7) * 0.3
        state = robot.compute(q, dq)
        target_p = state.tip_position + np.array([0.004, -0.002, 0.003])
        target_r = pin.exp3(np.array([0.02, -0.01, 0.03])) @ state.tip_rotation
        x_e = pose_error(target_p, target_r, state.tip_position, state.tip_rotation)
        tau = cartesian_compliance_torque(state.jacobian, x_e, state.tip_twist, K, np.zeros(6))

        # Potential P(q) = 1/2 X_e^T K X_e; a small joint step along tau lowers it.
        def potential(qq, target_p=target_p, target_r=target_r):
            s = robot.compute(qq, dynamics=False)
            e = pose_error(target_p, target_r, s.tip_position, s.tip_rotation)
            return 0.5 * e @ (K * e)

        step = 1e-7 * tau / np.linalg.norm(tau)
        assert potential(q + step) < potential(q)
        # Position part: dP/dq = -J^T K X_e (exact for the translational term).
        eps = 1e-6
        grad = np.array(
            [(potential(q + eps * np.eye(7)[i]) - potential(q - eps * np.eye(7)[i])) / (2 * eps) for i in range(7)]
        )
        np.testing.assert_allclose(-grad, tau, rtol=2e-2, atol=2e-2)
        damped = cartesian_compliance_torque(state.jacobian, np.zeros(6), state.tip_twist, K, D)
        np.testing.assert_allclose(damped, -state.jacobian.T @ (D * state.tip_twist))


def test_bad_input_names_argument(robot):
    state = robot.compute(np.full(7, 0.3))
    with pytest.raises(ValueError, match="stiffness"):
        cartesian_compliance_torque(state.jacobian, np.zeros(6), np.zeros(6), K[:5], D)
    with pytest.raises(ValueError, match="pose_err"):
        cartesian_compliance_torque(state.jacobian, [np.nan] * 6, np.zeros(6), K, D)
    with pytest.raises(ValueError, match="jacobian"):
        cartesian_compliance_torque(np.zeros((6, 6)), np.zeros(6), np.zeros(6), K, D)
