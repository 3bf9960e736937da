"""The simulated LWR 4+ behind an FRI-like interface (REFERENCE.md section 5), ROS-free.

The robot controller adds its own dynamic compensation (C_hat q_dot + g_hat, from the
nominal URDF) to the commanded torques, like KUKA's joint-impedance mode with zero
stiffness (Eq. 8); it reports measured joint positions, velocities, measured torques and
an external-torque estimate. The plant may differ from the model (realism profile).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from rcm_surgery.core.control_law import control_torque, joint_hold_torque, manual_torque
from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.sim.world import World, build_world

MODES = ("manual", "operative", "hold")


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


@dataclass
class DriverSettings:
    """Behaviour of the robot controller (robot_driver parameters)."""

    compensate_external_torque: bool = True  # add tau_ext_hat in Eq. 8 (paper: yes)
    manual_damping: np.ndarray | None = None  # N m s/rad in manual mode (hand-guiding feel)
    hold_stiffness: np.ndarray | None = None  # N m/rad
    hold_damping: np.ndarray | None = None  # N m s/rad
    limit_margin: float = 0.035  # rad before a position limit where the driver holds the robot

    def __post_init__(self) -> None:
        if self.manual_damping is None:
            self.manual_damping = np.array([2.0, 2.0, 1.0, 1.0, 0.5, 0.2, 0.2])
        if self.hold_stiffness is None:
            self.hold_stiffness = np.array([600.0, 600.0, 300.0, 300.0, 150.0, 60.0, 60.0])
        if self.hold_damping is None:
            self.hold_damping = np.array([40.0, 40.0, 20.0, 20.0, 8.0, 3.0, 3.0])


class SimulatedLWR:
    """MuJoCo plant + the robot controller's torque composition, one control cycle at a time."""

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
        self.mode = "manual"
        self.hold_configuration: np.ndarray | None = None
        self._qfrc_external = np.zeros(self.world.model.nv)
        self._last_tau = np.zeros(7)
        self.torque_limit = self.model.limits.effort
        self._gravity_data = mujoco.MjData(self.world.model)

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

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}: expected one of {MODES}")
        if mode == "hold" or mode != self.mode:
            self.hold_configuration = self.q
        self.mode = mode

    # -- one cycle -------------------------------------------------------------------------
    def _external_joint_torque(self, wrenches: list[AppliedWrench]) -> np.ndarray:
        """Generalised force of the applied wrenches (added to the dynamics), per dof."""
        m, d = self.world.model, self.data
        qfrc = np.zeros(m.nv)
        for wrench in wrenches:
            body = self.world.body_id(wrench.body)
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
        if np.any(profile.mass_scale != 1.0):
            estimate = estimate + self._plant_gravity(q) - self.model.coriolis_gravity(q, np.zeros(7))
        return estimate + profile.external_torque_bias + self.rng.normal(0.0, 1.0, 7) * profile.torque_noise_std

    def control(
        self, task_torque: np.ndarray, nullspace_torque: np.ndarray, external_estimate: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """tau_c for the current mode (Eq. 8 in operative, C q_dot + g in manual, joint hold)."""
        q, dq = self.q, self.dq
        compensation = self.model.coriolis_gravity(q, dq)
        if self.mode == "operative":
            tau_ext = external_estimate if self.settings.compensate_external_torque else np.zeros(7)
            return control_torque(task_torque, nullspace_torque, compensation, tau_ext, self.torque_limit)
        if self.mode == "manual":
            tau = manual_torque(compensation, dq, self.settings.manual_damping)
        else:
            tau = joint_hold_torque(
                q, dq, self.hold_configuration, self.settings.hold_stiffness, self.settings.hold_damping, compensation
            )
        clipped = np.clip(tau, -self.torque_limit, self.torque_limit)
        return clipped, bool(np.any(clipped != tau))

    def step(self, tau: np.ndarray, wrenches: list[AppliedWrench], duration: float) -> None:
        """Apply joint torque ``tau`` and ``wrenches`` (held constant) for ``duration`` s of physics."""
        m, d = self.world.model, self.data
        steps = max(1, round(duration / m.opt.timestep))
        for _ in range(steps):
            self._qfrc_external = self._external_joint_torque(wrenches)
            d.qfrc_applied[:] = self._qfrc_external
            d.qfrc_applied[self.world.dof_index] += tau
            mujoco.mj_step(m, d)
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
            saturated=False,
        )

    def near_joint_limit(self) -> str | None:
        """Which joint is within ``limit_margin`` of a position limit, if any."""
        q, lim, margin = self.q, self.model.limits, self.settings.limit_margin
        for i, name in enumerate(self.model.joint_names):
            if q[i] < lim.lower[i] + margin or q[i] > lim.upper[i] - margin:
                return f"{name} at {np.degrees(q[i]):.1f} deg, within {np.degrees(margin):.1f} deg of its limit"
        return None
