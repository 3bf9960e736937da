"""Eq. 12, its Jacobian, and the analytic IK parameterised by the swivel angle."""

import math

import numpy as np
import pytest

from conftest import random_configurations
from rcm_surgery.core.swivel import swivel_angle, swivel_jacobian, swivel_singular, swivel_state
from rcm_surgery.core.swivel_ik import ArmConfiguration, UnreachableError, inverse_kinematics


def _angle_diff(a, b):
    return abs(math.remainder(a - b, 2 * math.pi))


def test_atan2_form_equals_printed_eq12(robot):
    for q in random_configurations(robot, 300, seed=1):
        s = robot.compute(q, dynamics=False)
        if swivel_singular(s.shoulder, s.elbow, s.wrist):
            continue
        bs, se, sw, ew = s.shoulder, s.elbow - s.shoulder, s.wrist - s.shoulder, s.wrist - s.elbow
        n_ref, n_arm = np.cross(bs, sw), np.cross(se, ew)
        cosine = n_ref @ n_arm / (np.linalg.norm(n_ref) * np.linalg.norm(n_arm))
        printed = np.sign(np.cross(bs, se) @ sw) * math.acos(np.clip(cosine, -1, 1))
        assert _angle_diff(swivel_angle(s.shoulder, s.elbow, s.wrist), printed) < 1e-7


def test_ik_reproduces_pose_and_swivel(robot):
    rng = np.random.default_rng(2)
    checked = 0
    for q in random_configurations(robot, 1000, seed=2):
        s = robot.compute(q, dynamics=False)
        if swivel_singular(s.shoulder, s.elbow, s.wrist):
            continue
        psi = rng.uniform(-math.pi, math.pi)
        q_ik = inverse_kinematics(robot, s.tip_position, s.tip_rotation, psi, ArmConfiguration.of(q))
        r = robot.compute(q_ik, dynamics=False)
        assert np.linalg.norm(r.tip_position - s.tip_position) < 1e-9
        rotation_error = np.linalg.norm(np.array(r.tip_rotation.T @ s.tip_rotation - np.eye(3)))
        assert rotation_error < 1e-9
        if not swivel_singular(r.shoulder, r.elbow, r.wrist):
            assert _angle_diff(swivel_angle(r.shoulder, r.elbow, r.wrist), psi) < 1e-9
        # With the configuration's own psi the IK returns the original joints.
        psi0 = swivel_angle(s.shoulder, s.elbow, s.wrist)
        q_back = inverse_kinematics(robot, s.tip_position, s.tip_rotation, psi0, ArmConfiguration.of(q))
        assert max(_angle_diff(a, b) for a, b in zip(q_back, q)) < 1e-8
        checked += 1
    assert checked > 900


def test_swivel_jacobian_matches_finite_differences(robot):
    for q in random_configurations(robot, 200, seed=3, margin=0.05):
        s = robot.compute(q, dynamics=False)
        state = swivel_state(s.shoulder, s.elbow, s.wrist)
        if state.singular:
            continue
        jac = swivel_jacobian(state, s.elbow_jacobian, s.wrist_jacobian)
        eps = 1e-7
        numeric = np.zeros(7)
        for i in range(7):
            lo = robot.compute(q - eps * np.eye(7)[i], dynamics=False)
            hi = robot.compute(q + eps * np.eye(7)[i], dynamics=False)
            delta = swivel_angle(hi.shoulder, hi.elbow, hi.wrist) - swivel_angle(lo.shoulder, lo.elbow, lo.wrist)
            numeric[i] = math.remainder(delta, 2 * math.pi) / (2 * eps)
        np.testing.assert_allclose(jac, numeric, atol=1e-5 * max(1.0, np.abs(numeric).max()))
        # The tangent t points where psi grows.
        assert state.jacobian_elbow @ state.tangent > 0


def test_singularities_detected(robot):
    stretched = robot.compute(np.array([0.2, 0.5, 0.1, 0.0, 0.3, 0.4, 0.0]), dynamics=False)
    assert swivel_singular(stretched.shoulder, stretched.elbow, stretched.wrist)
    # Wrist on the base axis: -0.4 sin(q2) - 0.39 sin(q2 - q4) = 0 in the x-z plane.
    q2 = 0.5
    q4 = q2 - math.asin(-0.4 / 0.39 * math.sin(q2))
    on_axis = robot.compute(np.array([0.0, q2, 0.0, q4, 0.0, 0.0, 0.0]), dynamics=False)
    assert np.linalg.norm(on_axis.wrist[:2]) < 1e-12
    assert swivel_singular(on_axis.shoulder, on_axis.elbow, on_axis.wrist)
    regular = robot.compute(np.array([0.3, q2, 0.2, q4 + 0.3, 0.0, 0.0, 0.0]), dynamics=False)
    assert not swivel_singular(regular.shoulder, regular.elbow, regular.wrist)


def test_unreachable_pose_is_reported(robot):
    with pytest.raises(UnreachableError, match="shoulder-wrist distance"):
        inverse_kinematics(robot, np.array([1.5, 0.0, 0.3]), np.eye(3), 0.0, ArmConfiguration(1, 1, 1))
    with pytest.raises(ValueError, match="tip_position"):
        inverse_kinematics(robot, np.array([np.nan, 0.0, 0.3]), np.eye(3), 0.0, ArmConfiguration(1, 1, 1))
    with pytest.raises(ValueError, match="psi"):
        inverse_kinematics(robot, np.array([0.5, 0.0, 0.3]), np.eye(3), np.inf, ArmConfiguration(1, 1, 1))
