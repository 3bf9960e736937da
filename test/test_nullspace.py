"""Eq. 11, 13, 14: projector, secondary task and the swivel virtual force."""

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_configurations
from rcm_surgery.core.nullspace import (
    inertia_weighted_projector,
    nullspace_torque,
    secondary_task_torque,
    swivel_virtual_force,
)
from rcm_surgery.core.swivel import swivel_force_vector, swivel_jacobian, swivel_state
from rcm_surgery.core.swivel_compliance import SwivelComplianceController, SwivelComplianceParameters


def _inverse_mass(robot, q):
    pin.computeMinverse(robot.model, robot.data, q)
    upper = robot.data.Minv
    return np.triu(upper) + np.triu(upper, 1).T


def test_projector_is_dynamically_consistent_and_idempotent(robot):
    rng = np.random.default_rng(11)
    for q in random_configurations(robot, 300, seed=5):
        state = robot.compute(q)
        m_inv = _inverse_mass(robot, q)
        projection = inertia_weighted_projector(state.jacobian, m_inv)
        if projection.damped:
            continue
        tau = rng.normal(size=7) * 10.0
        leak = state.jacobian @ m_inv @ (projection.projector @ tau)
        scale = np.linalg.norm(state.jacobian @ m_inv @ tau)
        assert np.linalg.norm(leak) <= 1e-9 * scale
        n = projection.projector
        np.testing.assert_allclose(n @ n, n, atol=1e-9 * np.abs(n).max())
        # J_M^+ is a generalized inverse: J J_M^+ = I.
        np.testing.assert_allclose(state.jacobian @ projection.pseudo_inverse, np.eye(6), atol=1e-8)


def test_damped_fallback_near_singularity(robot):
    q = np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0])  # stretched elbow, wrist on axis: singular J
    state = robot.compute(q)
    projection = inertia_weighted_projector(state.jacobian, _inverse_mass(robot, q))
    assert projection.damped
    assert np.all(np.isfinite(projection.projector))


def test_positive_swivel_force_raises_psi(robot):
    """A positive F_psi_z through N accelerates psi upwards (q_dot = 0)."""
    checked = 0
    for q in random_configurations(robot, 300, seed=6, margin=0.1):
        state = robot.compute(q)
        swivel = swivel_state(state.shoulder, state.elbow, state.wrist)
        if swivel.singular:
            continue
        m_inv = _inverse_mass(robot, q)
        projection = inertia_weighted_projector(state.jacobian, m_inv)
        if projection.damped:
            continue
        tau_s = secondary_task_torque(state.elbow_jacobian, swivel_force_vector(10.0, swivel), np.zeros(7))
        qdd = m_inv @ nullspace_torque(projection.projector, tau_s)
        psi_ddot = swivel_jacobian(swivel, state.elbow_jacobian, state.wrist_jacobian) @ qdd
        assert psi_ddot > 0.0
        # ... and does not accelerate the tool (dynamic consistency).
        assert np.linalg.norm(state.jacobian @ qdd) < 1e-9 * max(1.0, abs(psi_ddot))
        checked += 1
    assert checked > 200


def test_swivel_virtual_force_piecewise():
    k, d = 150.0, 5.0
    assert swivel_virtual_force(0.0, 1.0, -0.5, 0.5, k, d) == 0.0
    assert swivel_virtual_force(-0.6, 0.0, -0.5, 0.5, k, d) == pytest.approx(15.0)
    assert swivel_virtual_force(-0.6, -0.2, -0.5, 0.5, k, d) == pytest.approx(16.0)
    assert swivel_virtual_force(0.7, 0.0, -0.5, 0.5, k, d) == pytest.approx(-30.0)
    assert swivel_virtual_force(0.7, 0.4, -0.5, 0.5, k, d) == pytest.approx(-32.0)
    with pytest.raises(ValueError, match="psi_min"):
        swivel_virtual_force(0.0, 0.0, 0.5, 0.5, k, d)
    with pytest.raises(ValueError, match="psi"):
        swivel_virtual_force(np.nan, 0.0, -0.5, 0.5, k, d)


def test_secondary_task_subtracts_external_torque(robot):
    state = robot.compute(np.full(7, 0.4))
    force = np.array([1.0, -2.0, 3.0])
    tau_ext = np.arange(7.0)
    tau_s = secondary_task_torque(state.elbow_jacobian, force, tau_ext)
    np.testing.assert_allclose(tau_s, state.elbow_jacobian.T @ force - tau_ext)
    # The elbow depends on q1, q2 only: J_e^T F has zeros from joint 3 on (paper's 4-joint J_e).
    np.testing.assert_allclose((state.elbow_jacobian.T @ force)[2:], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="external_torque"):
        secondary_task_torque(state.elbow_jacobian, force, np.zeros(6))


def test_controller_applies_eq14_only_when_compliance_is_enabled(robot):
    from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics

    tip, rotation = np.array([-0.46, 0.38, 0.11]), pin.rpy.rpyToMatrix(3.0529, -0.1727, 2.5618)
    q = inverse_kinematics(robot, tip, rotation, 0.3, ArmConfiguration(1, -1, 1))  # psi = 0.3 > swivel_max
    params = SwivelComplianceParameters(swivel_min=-0.2, swivel_max=0.2, use_feasible_range=False, d_psi_free=0.0)
    controller = SwivelComplianceController(robot, params)
    out = controller.step(q, np.zeros(7), np.zeros(7))
    assert out.psi == pytest.approx(0.3, abs=1e-9)
    assert out.force == pytest.approx(150.0 * (0.2 - 0.3))  # Eq. 14 beyond psi_max_f, at rest
    params.compliance_enabled = False
    assert controller.step(q, np.zeros(7), np.zeros(7)).force == 0.0
    # Between the limits only the (optional) free-zone damping acts, against psi_dot.
    inside = inverse_kinematics(robot, tip, rotation, 0.0, ArmConfiguration(1, -1, 1))
    params.compliance_enabled, params.d_psi_free = True, 50.0
    state = robot.compute(inside, dynamics=False)
    swivel = swivel_state(state.shoulder, state.elbow, state.wrist)
    dq = np.linalg.pinv(swivel_jacobian(swivel, state.elbow_jacobian, state.wrist_jacobian)[None, :])[:, 0] * 0.1
    out = controller.step(inside, dq, np.zeros(7))
    assert out.psi_dot == pytest.approx(0.1, rel=1e-6)
    assert out.force == pytest.approx(-5.0, rel=1e-6)


def _swept_task(model, amplitude: float, cycles: int):
    """Joint states along the "S" task through the trocar with the swivel swept +-``amplitude`` rad (IK)."""
    import math

    from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics
    from rcm_surgery.core.task_paths import task_path
    from rcm_surgery.core.trajectory import TrajectoryGenerator
    from rcm_surgery.scenario.experiment import task_specs
    from rcm_surgery.scenario.scene import load_scene
    from rcm_surgery.sim.initial_pose import initial_configuration

    scene = load_scene()
    q0 = initial_configuration(model, [0.0], [-0.4502, 0.3633, 0.2081], [3.0529, -0.1727, 2.5618], 0.0, [1, -1, 1])
    config = ArmConfiguration.of(q0)
    rotation = model.compute(q0, dynamics=False).tip_rotation
    at_trocar = model.compute(inverse_kinematics(model, scene.incision, rotation, 0.0, config), dynamics=False)
    generator = TrajectoryGenerator(model)
    generator.register_trocar(at_trocar)
    generator.track(at_trocar, 0.0)
    generator.set_path(task_path(task_specs()["s"], 2, scene.board_pose), 0.0, at_trocar)
    previous, states = at_trocar.q, []
    for k in range(cycles):
        t = k * 0.002
        desired = generator.step(None, t)
        psi = amplitude * math.sin(2.0 * math.pi * 0.25 * t)
        q = inverse_kinematics(model, desired.position, desired.rotation, psi, config)
        states.append((t, q, (q - previous) / 0.002))
        previous = q
    return states


@pytest.mark.parametrize("limit", [0.6, 2.0])
def test_feasible_range_every_20_ms_stays_close_to_every_cycle(robot, limit):
    """The feasible range computed every feasible_period (20 ms) instead of every cycle: with the
    experiments' working limits (+-0.6 rad) nothing changes; with +-2 rad, clamped into the feasible
    interval in every cycle of a task with the swivel swept +-1.2 rad, the applied limits lag by
    < 25 mrad (measured 16.5) and the force and torque are the same."""
    states = _swept_task(robot, 1.2, 3000)

    def run(period: float):
        params = SwivelComplianceParameters(
            swivel_min=-limit, swivel_max=limit, d_psi_free=50.0, feasible_period=period
        )
        controller = SwivelComplianceController(robot, params)
        return [controller.step(q, dq, np.zeros(7), t) for t, q, dq in states]

    every, periodic = run(0.0), run(0.02)
    clamped = sum(out.limits != (-limit, limit) for out in every)
    lag = max(max(abs(a.limits[0] - b.limits[0]), abs(a.limits[1] - b.limits[1])) for a, b in zip(every, periodic))
    force = max(abs(a.force - b.force) for a, b in zip(every, periodic))
    torque = max(np.abs(a.torque - b.torque).max() for a, b in zip(every, periodic))
    if limit == 0.6:
        assert clamped == 0 and lag == 0.0 and torque == 0.0
    else:
        assert clamped == len(every), "the feasible interval must clamp the working limits throughout"
        assert 0.0 < lag < 0.025, f"working limits lag by {lag:.4f} rad"
        assert force < 1e-9 and torque < 1e-9, (force, torque)
