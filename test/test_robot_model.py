"""The robot description matches docs/reference.md section 1 and the DH model used by the IK."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.description import robot_description


def test_description_matches_reference(robot):
    assert robot.joint_names == (
        "lwr_a1_joint",
        "lwr_a2_joint",
        "lwr_e1_joint",
        "lwr_a3_joint",
        "lwr_a4_joint",
        "lwr_a5_joint",
        "lwr_a6_joint",
    )
    np.testing.assert_allclose(robot.segment_lengths, (0.3105, 0.4, 0.39, 0.078), atol=1e-12)
    np.testing.assert_allclose(np.degrees(robot.limits.upper), [170, 120, 170, 120, 170, 120, 170], atol=1e-5)
    np.testing.assert_allclose(robot.limits.lower, -robot.limits.upper)
    np.testing.assert_allclose(robot.limits.effort, [176, 176, 100, 100, 100, 38, 38])
    np.testing.assert_allclose(np.degrees(robot.limits.velocity), [110, 110, 128, 128, 204, 184, 184], atol=1e-5)
    masses = [inertia.mass for inertia in robot.model.inertias[1:]]
    # link 7 carries the fixed tool (0.2 kg) merged by pinocchio.
    np.testing.assert_allclose(masses, [2.35, 2.35, 2.35, 2.35, 2.35, 1.1, 0.45])
    assert robot.tool_length == pytest.approx(0.30)
    assert np.all(robot.limits.armature > 0)


def test_standard_dh_forward_kinematics_agrees(robot):
    """docs/reference.md section 1: a = 0, d = [0.3105, 0, 0.4, 0, 0.39, 0, 0.078], alpha alternating."""
    d = [0.3105, 0, 0.4, 0, 0.39, 0, 0.078]
    alpha = [math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, 0]
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = rng.uniform(robot.limits.lower, robot.limits.upper)
        t = np.eye(4)
        for qi, di, ai in zip(q, d, alpha):
            ct, st, ca, sa = math.cos(qi), math.sin(qi), math.cos(ai), math.sin(ai)
            t = t @ np.array([[ct, -st * ca, st * sa, 0], [st, ct * ca, -ct * sa, 0], [0, sa, ca, di], [0, 0, 0, 1]])
        state = robot.compute(q, dynamics=False)
        flange = robot.flange_from_tip(state.tip_position, state.tip_rotation)
        np.testing.assert_allclose(flange, t[:3, 3], atol=1e-12)
        np.testing.assert_allclose(state.tip_rotation, t[:3, :3], atol=1e-12)


def test_tool_length_parameter():
    longer = RobotModel(robot_description(tool_length_m=0.42))
    assert longer.tool_length == pytest.approx(0.42)
    root = ET.fromstring(robot_description(tool_length_m=0.42))
    inertia = root.find("link[@name='tool_link']/inertial/inertia")
    assert float(inertia.get("ixx")) == pytest.approx(0.2 * (3 * 0.005**2 + 0.42**2) / 12)
    state = longer.compute(np.zeros(7), dynamics=False)
    assert state.tip_position[2] == pytest.approx(1.1785 + 0.42)
    with pytest.raises(ValueError, match="tool_length_m"):
        robot_description(tool_length_m=float("nan"))


def test_bad_joint_vectors_are_rejected(robot):
    with pytest.raises(ValueError, match="q"):
        robot.compute(np.zeros(6))
    with pytest.raises(ValueError, match="dq"):
        robot.compute(np.zeros(7), [0, 0, 0, 0, 0, 0, np.inf])
