"""The nullspace_controller node's core: swivel-angle null-space compliance (Eq. 11-14)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rcm_surgery.core.feasible_swivel import SwivelLimits, containing_interval, feasible_swivel_intervals
from rcm_surgery.core.nullspace import (
    inertia_weighted_projector,
    nullspace_torque,
    secondary_task_torque,
    swivel_virtual_force,
)
from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel import swivel_force_vector, swivel_jacobian, swivel_state
from rcm_surgery.core.swivel_ik import UnreachableError, state_parameterization
from rcm_surgery.core.validation import finite_array


@dataclass
class SwivelComplianceParameters:
    """Parameters of the null-space compliance (paper Sec. 2.3 and 5)."""

    swivel_min: float = -0.6  # psi_min_f, working lower limit (rad)
    swivel_max: float = 0.6  # psi_max_f, working upper limit (rad)
    k_psi: float = 150.0  # N/rad (paper)
    d_psi: float = 5.0  # N s/rad (paper)
    # Extension, not in the paper: swivel damping between the working limits (Eq. 14 has
    # F = 0 there). The simulated null space has no friction to stop the elbow otherwise.
    d_psi_free: float = 0.0  # N s/rad
    compliance_enabled: bool = True  # False: F_psi_z = 0 (Experiment 1 after 105 s)
    use_feasible_range: bool = True  # clamp the working limits into the feasible interval
    feasible_margin: float = 0.25  # rad kept between working and feasible limits (> push overshoot)
    # s of sim time between two computations of the feasible range (0 = every cycle): it follows
    # the wrist pose, which moves little in one cycle, and costs as much as the rest of the cycle.
    feasible_period: float = 0.02

    def validate(self) -> None:
        values = (
            self.swivel_min,
            self.swivel_max,
            self.k_psi,
            self.d_psi,
            self.d_psi_free,
            self.feasible_margin,
            self.feasible_period,
        )
        if not all(math.isfinite(v) for v in values):
            raise ValueError("swivel parameters must be finite")
        if not -math.pi <= self.swivel_min < self.swivel_max <= math.pi:
            raise ValueError(f"need -pi <= swivel_min < swivel_max <= pi, got {self.swivel_min}, {self.swivel_max}")
        if min(self.k_psi, self.d_psi, self.d_psi_free, self.feasible_margin, self.feasible_period) < 0.0:
            raise ValueError("k_psi, d_psi, d_psi_free, feasible_margin and feasible_period must be non-negative")


@dataclass
class SwivelOutput:
    """One cycle of the null-space controller."""

    torque: np.ndarray  # tau_N (N m)
    psi: float
    psi_dot: float
    force: float  # F_psi_z (N)
    feasible: list[tuple[float, float]]
    limits: tuple[float, float]  # the working limits actually applied
    singular: bool  # swivel angle undefined: psi held, F_psi_z = 0
    damped: bool  # Eq. 11's damped fallback was used


class SwivelComplianceController:
    """Eq. 11 (N), Eq. 12 (psi), Eq. 13 (tau_s), Eq. 14 (F_psi_z) each cycle; the feasible range every
    ``feasible_period`` s of sim time (deterministic: at the first cycle at or after each due time)."""

    def __init__(self, model: RobotModel, params: SwivelComplianceParameters | None = None) -> None:
        self.model = model
        self.params = params or SwivelComplianceParameters()
        self.params.validate()
        self.joint_limits = SwivelLimits(model.limits.lower, model.limits.upper)
        self._last_psi = 0.0
        self._last_feasible: list[tuple[float, float]] = []
        self._feasible_due: float | None = None  # sim time (s) of the next feasible-range computation

    def working_limits(self, psi: float, feasible: list[tuple[float, float]]) -> tuple[float, float]:
        """[psi_min_f, psi_max_f] clamped into the feasible interval holding psi (docs/reference.md section 3)."""
        lo, hi = self.params.swivel_min, self.params.swivel_max
        interval = containing_interval(feasible, psi) if self.params.use_feasible_range else None
        if interval is not None:
            margin = self.params.feasible_margin
            lo, hi = max(lo, interval[0] + margin), min(hi, interval[1] - margin)
            if lo >= hi:  # feasible interval narrower than the margins: hold its middle
                lo = hi = 0.5 * (interval[0] + interval[1])
                lo, hi = lo - 1e-6, hi + 1e-6
        return lo, hi

    def step(
        self, q: object, dq: object, external_torque: object, t: float | None = None, validate: bool = True
    ) -> SwivelOutput:
        """tau_N for the measured state and tau_ext_hat (Eq. 7 convention) at sim time ``t`` (s).

        Without ``t`` the feasible range is computed every call. ``validate=False``: the node
        checked the inputs (7 finite joint positions, velocities and torques) where they came in."""
        tau_ext = finite_array(external_torque, "external_torque", (7,)) if validate else external_torque
        state = self.model.compute(q, dq, dynamics=False, inverse_inertia=True, validate=validate)
        projection = inertia_weighted_projector(state.jacobian, state.mass_matrix_inverse, validate=False)
        swivel = swivel_state(state.shoulder, state.elbow, state.wrist)
        feasible = self._last_feasible
        if self.params.use_feasible_range and self._feasible_is_due(t):
            try:
                feasible = feasible_swivel_intervals(state_parameterization(self.model, state), self.joint_limits)
            except UnreachableError:
                feasible = []
            self._last_feasible = feasible
        if swivel.singular:
            psi, psi_dot, force = self._last_psi, 0.0, 0.0
            limits = self.working_limits(psi, feasible)
        else:
            psi = swivel.psi
            psi_dot = float(swivel_jacobian(swivel, state.elbow_jacobian, state.wrist_jacobian) @ state.dq)
            limits = self.working_limits(psi, feasible)
            if self.params.compliance_enabled:
                force = swivel_virtual_force(
                    psi, psi_dot, limits[0], limits[1], self.params.k_psi, self.params.d_psi, validate=False
                )
                if limits[0] < psi < limits[1]:
                    force -= self.params.d_psi_free * psi_dot
            else:  # Eq. 14 off (F_psi_z = 0); the extension's damping, a stand-in for friction, stays
                force = -self.params.d_psi_free * psi_dot
            self._last_psi = psi
        tau_s = secondary_task_torque(state.elbow_jacobian, swivel_force_vector(force, swivel), tau_ext, validate=False)
        return SwivelOutput(
            torque=nullspace_torque(projection.projector, tau_s),
            psi=psi,
            psi_dot=psi_dot,
            force=force,
            feasible=feasible,
            limits=limits,
            singular=swivel.singular,
            damped=projection.damped,
        )

    def _feasible_is_due(self, t: float | None) -> bool:
        """Whether the feasible range is computed at sim time ``t``: every call without a time, else at the first
        call and then once per ``feasible_period`` (a time going back, a new run, starts over)."""
        period = self.params.feasible_period
        if t is None or period <= 0.0:
            return True
        due = self._feasible_due
        if due is not None and due - period - 1e-9 <= t < due - 1e-9:
            return False
        self._feasible_due = t + period
        return True
