"""The simulated LWR 4+ plant and its controller's torque composition (docs/reference.md section 5), ROS-free.

The robot controller adds its own dynamic compensation (C_hat q_dot + g_hat, from the
nominal URDF) to the commanded torques, like KUKA's joint-impedance mode with zero
stiffness (Eq. 8); it reports measured joint positions, velocities, measured torques and
an external-torque estimate. The plant may differ from the model (realism profile).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from rcm_surgery.core.control_law import control_torque, joint_hold_torque, manual_torque, saturate
from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.sim.world import World, build_world


@dataclass(frozen=True)
class AppliedWrench:
    """A wrench on a body: force (N) and torque (N m) in the body's frame, at its origin."""

    body: str
    force: np.ndarray
    torque: np.ndarray


@dataclass
class Measurement:
    """What the robot reports each cycle."""

    time: float  # s of simulated time
    q: np.ndarray
    dq: np.ndarray
    measured_torque: np.ndarray  # N m, the joint torque sensors
    external_torque: np.ndarray  # N m, tau_ext_hat in Eq. 7's convention (taken away by contacts)
    commanded_torque: np.ndarray  # N m, tau_c actually applied (after saturation)
    tip_position: np.ndarray
    tip_rotation: np.ndarray
    saturated: bool


# Defaults of the robot controller's behaviour (the robot_driver parameters of the same names).
MANUAL_DAMPING = (2.0, 2.0, 1.0, 1.0, 0.5, 0.2, 0.2)  # N m s/rad: hand-guiding feel (assumption)
HOLD_STIFFNESS = (600.0, 600.0, 300.0, 300.0, 150.0, 60.0, 60.0)  # N m/rad
HOLD_DAMPING = (40.0, 40.0, 20.0, 20.0, 8.0, 3.0, 3.0)  # N m s/rad
LIMIT_MARGIN = 0.035  # rad before a position limit where operative mode holds


@dataclass
class DriverSettings:
    """Behaviour of the robot controller (robot_driver parameters)."""

    compensate_external_torque: bool = True  # add tau_ext_hat in Eq. 8 (paper: yes)
    manual_damping: np.ndarray = field(default_factory=lambda: np.array(MANUAL_DAMPING))
    hold_stiffness: np.ndarray = field(default_factory=lambda: np.array(HOLD_STIFFNESS))
    hold_damping: np.ndarray = field(default_factory=lambda: np.array(HOLD_DAMPING))
    # The hold engages the joint brakes, as the LWR's safety stop does: the arm stays where it is
    # however hard it is pushed. Without them it holds by joint impedance (hold_stiffness, hold_damping).
    hold_brakes: bool = True
    limit_margin: float = LIMIT_MARGIN


class SimulatedLWR:
    """MuJoCo plant + the robot controller's torque composition, one control cycle at a time.

    The mode (manual, operative, hold) is owned by ``sim.modes.ModeSupervisor``; ``control``
    takes it as an argument and ``latch_hold_configuration`` records where a hold holds.
    """

    def __init__(
        self, world: World | None = None, model: RobotModel | None = None, settings: DriverSettings | None = None
    ) -> None:
        self.world = world or build_world("ideal")
        self.model = model or RobotModel()
        if tuple(self.model.joint_names) != self.world.joint_names:
            raise ValueError("the controllers' model and the plant have different joints")
        self.settings = settings or DriverSettings()
        self.data = mujoco.MjData(self.world.model)
        self.rng = np.random.default_rng(self.world.profile.seed)
        self.hold_configuration: np.ndarray | None = None
        self._qfrc_external = np.zeros(self.world.model.nv)
        self._last_tau = np.zeros(7)
        self._saturated = False  # whether the last control() clipped tau_c
        self.torque_limit = self.model.limits.effort
        self._gravity_data = mujoco.MjData(self.world.model)
        self._body_ids: dict[str, int] = {}
        self._zero = np.zeros(7)
        self._model_error = bool(np.any(self.world.profile.mass_scale != 1.0))

    # -- configuration ---------------------------------------------------------------------
    def reset(self, q: np.ndarray) -> None:
        """Place the robot at rest at ``q`` (checked against the joint limits)."""
        q = np.asarray(q, dtype=float)
        lim = self.model.limits
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"initial configuration must be 7 finite joint angles, got {q}")
        if np.any(q < lim.lower) or np.any(q > lim.upper):
            raise ValueError(f"initial configuration outside the joint limits: {np.round(q, 4).tolist()}")
        mujoco.mj_resetData(self.world.model, self.data)
        self.data.qpos[self.world.qpos_index] = q
        mujoco.mj_forward(self.world.model, self.data)
        self.hold_configuration = q.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.world.qpos_index].copy()

    @property
    def dq(self) -> np.ndarray:
        return self.data.qvel[self.world.dof_index].copy()

    def latch_hold_configuration(self) -> None:
        """The hold mode holds the configuration of this instant."""
        self.hold_configuration = self.q

    # -- one cycle -------------------------------------------------------------------------
    def _external_joint_torque(self, wrenches: list[AppliedWrench]) -> np.ndarray:
        """Generalised force of the applied wrenches (added to the dynamics), per dof."""
        m, d = self.world.model, self.data
        qfrc = np.zeros(m.nv)
        for wrench in wrenches:
            body = self._body_ids.get(wrench.body)
            if body is None:
                body = self._body_ids[wrench.body] = self.world.body_id(wrench.body)
            rotation = d.xmat[body].reshape(3, 3)
            mujoco.mj_applyFT(m, d, rotation @ wrench.force, rotation @ wrench.torque, d.xpos[body], body, qfrc)
        return qfrc

    def _plant_gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) of the plant (for the estimator's view of the model error)."""
        m, d = self.world.model, self._gravity_data
        d.qpos[self.world.qpos_index] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        return d.qfrc_bias[self.world.dof_index].copy()

    def external_torque_estimate(self) -> np.ndarray:
        """tau_ext_hat (Eq. 7 convention): the contact torque, plus what the model does not explain.

        Like KUKA's estimate, every torque the nominal model does not explain is attributed to
        contact: statically the gravity error g(q) - g_hat(q); plus the profile's bias and noise.
        """
        q = self.q
        profile = self.world.profile
        estimate = -self._qfrc_external[self.world.dof_index]
        if self._model_error:
            estimate = estimate + self._plant_gravity(q) - self.model.coriolis_gravity(q, self._zero, validate=False)
        return estimate + profile.external_torque_bias + self.rng.normal(0.0, 1.0, 7) * profile.torque_noise_std

    def control(
        self, mode: str, task_torque: np.ndarray, nullspace_torque: np.ndarray, external_estimate: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """(tau_c, saturated) for ``mode``: Eq. 8 in operative, C q_dot + g in manual, the joint hold in hold."""
        q, dq = self.q, self.dq
        compensation = self.model.coriolis_gravity(q, dq, validate=False)  # the plant's own state
        if mode == "operative":
            tau_ext = external_estimate if self.settings.compensate_external_torque else self._zero
            tau, self._saturated = control_torque(
                task_torque, nullspace_torque, compensation, tau_ext, self.torque_limit
            )
            return tau, self._saturated
        if mode == "manual":
            tau = manual_torque(compensation, dq, self.settings.manual_damping)
        else:
            tau = joint_hold_torque(
                q, dq, self.hold_configuration, self.settings.hold_stiffness, self.settings.hold_damping, compensation
            )
        tau, self._saturated = saturate(tau, self.torque_limit)
        return tau, self._saturated

    def step(self, tau: np.ndarray, wrenches: list[AppliedWrench], duration: float, braked: bool = False) -> None:
        """Apply joint torque ``tau`` and ``wrenches`` (held constant) for ``duration`` s of physics.

        ``braked``: the joint brakes hold the arm at the hold configuration (ideal brakes: they
        grip within the physics step; the wrenches still count in the torque estimate)."""
        m, d = self.world.model, self.data
        steps = max(1, round(duration / m.opt.timestep))
        for _ in range(steps):
            self._qfrc_external = self._external_joint_torque(wrenches)
            d.qfrc_applied[:] = self._qfrc_external
            d.qfrc_applied[self.world.dof_index] += tau
            mujoco.mj_step(m, d)
            if braked:
                d.qpos[self.world.qpos_index] = self.hold_configuration
                d.qvel[self.world.dof_index] = 0.0
        # mj_step leaves the body poses of the step's start: the tool pose must be that of the new q.
        mujoco.mj_kinematics(m, d)
        self._last_tau = tau

    def measure(self, external_estimate: np.ndarray) -> Measurement:
        profile = self.world.profile
        noise = self.rng.normal(0.0, 1.0, 7)
        q = self.q + self.rng.normal(0.0, profile.position_noise_std, 7) if profile.position_noise_std else self.q
        tip = self.data.xpos[self.world.tool_tip_body].copy()
        return Measurement(
            time=self.time,
            q=q,
            dq=self.dq,
            measured_torque=self._last_tau + noise * profile.torque_noise_std,
            external_torque=external_estimate,
            commanded_torque=self._last_tau.copy(),
            tip_position=tip,
            tip_rotation=self.data.xmat[self.world.tool_tip_body].reshape(3, 3).copy(),
            saturated=self._saturated,
        )

    def near_joint_limit(self) -> str | None:
        """Which joint is within ``limit_margin`` of a position limit, if any."""
        q, lim, margin = self.q, self.model.limits, self.settings.limit_margin
        near = (q < lim.lower + margin) | (q > lim.upper - margin)
        if not near.any():  # the common case, checked every operative cycle
            return None
        i = int(np.argmax(near))
        name = self.model.joint_names[i]
        return f"{name} at {np.degrees(q[i]):.1f} deg, within {np.degrees(margin):.1f} deg of its limit"
