"""nullspace_controller: swivel-angle null-space compliance (Eq. 11-14) with the feasible range.

Cycle k: lwr/joint_states and lwr/external_torque stamped k -> lwr/command/nullspace_torque,
swivel/state (JointState "swivel": position psi, velocity psi_dot, effort F_psi_z) and
swivel/limits (JointState: working_min, working_max, then feasible_min_i, feasible_max_i).
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

from sensor_msgs.msg import JointState

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.core.swivel_compliance import SwivelComplianceController, SwivelComplianceParameters
from rcm_surgery.ros import interfaces as io
from rcm_surgery.ros.messages import all_finite, joint_arrays, stamp_ns
from rcm_surgery.ros.pairing import StampPairing
from rcm_surgery.ros.parameters import INPUT_SYNCHRONIZATION, ParameterSpec, ValidatedParameters
from rcm_surgery.ros.process import ProcessNode, spin_nodes

DEFAULTS = SwivelComplianceParameters()


def _below_max(value: float, current: dict) -> str | None:
    return None if value < current["swivel_max"] else f"swivel_min ({value}) must be below swivel_max"


def _above_min(value: float, current: dict) -> str | None:
    return None if value > current["swivel_min"] else f"swivel_max ({value}) must be above swivel_min"


PARAMETERS = (
    INPUT_SYNCHRONIZATION,
    ParameterSpec(
        "swivel_min",
        DEFAULTS.swivel_min,
        "psi_min_f, working lower limit (rad)",
        low=-math.pi,
        high=math.pi,
        check=_below_max,
    ),
    ParameterSpec(
        "swivel_max",
        DEFAULTS.swivel_max,
        "psi_max_f, working upper limit (rad)",
        low=-math.pi,
        high=math.pi,
        check=_above_min,
    ),
    ParameterSpec("k_psi", DEFAULTS.k_psi, "swivel stiffness k_psi (N/rad), Eq. 14", low=0.0, high=10000.0),
    ParameterSpec(
        "d_psi", DEFAULTS.d_psi, "swivel damping d_psi beyond the limits (N s/rad), Eq. 14", low=0.0, high=1000.0
    ),
    ParameterSpec(
        "d_psi_free",
        DEFAULTS.d_psi_free,
        "extension: swivel damping between the limits (N s/rad); paper: 0",
        low=0.0,
        high=1000.0,
    ),
    ParameterSpec(
        "compliance_enabled", DEFAULTS.compliance_enabled, "False sets F_psi_z = 0 (Experiment 1 after 105 s)"
    ),
    ParameterSpec(
        "use_feasible_range",
        DEFAULTS.use_feasible_range,
        "clamp the working limits into the feasible interval holding psi",
    ),
    ParameterSpec(
        "feasible_margin", DEFAULTS.feasible_margin, "rad kept between working and feasible limits", low=0.0, high=1.0
    ),
)


class NullspaceControllerNode(ProcessNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("nullspace_controller", **kwargs)
        self.params = ValidatedParameters(self, PARAMETERS, self._on_parameters)
        model = RobotModel()
        self.joint_names = list(model.joint_names)
        self.controller = SwivelComplianceController(model, self._core_parameters())
        self.parameters_changed = False
        self.command = JointState(name=self.joint_names)
        self.swivel = JointState(name=["swivel"])
        self.limits = JointState()
        self.pub_command = io.publisher(self, io.NULLSPACE_TORQUE)
        self.pub_swivel = io.publisher(self, io.SWIVEL_STATE)
        self.pub_limits = io.publisher(self, io.SWIVEL_LIMITS)
        self.pairing = StampPairing(("state", "external"), self._cycle, self.params["input_synchronization"])
        io.subscription(self, io.JOINT_STATES, lambda m: self.pairing.add("state", stamp_ns(m.header.stamp), m))
        io.subscription(self, io.EXTERNAL_TORQUE, lambda m: self.pairing.add("external", stamp_ns(m.header.stamp), m))

    def _core_parameters(self) -> SwivelComplianceParameters:
        return SwivelComplianceParameters(**{f.name: self.params[f.name] for f in fields(SwivelComplianceParameters)})

    def _on_parameters(self, changed: dict[str, Any]) -> None:
        self.parameters_changed = True  # applied at the start of the next cycle

    def _cycle(self, state: JointState, external: JointState) -> None:
        if self.parameters_changed:
            self.controller.params = self._core_parameters()
            self.parameters_changed = False
        try:
            q, dq = joint_arrays(state, self.joint_names)
            if len(external.effort) != 7 or not all_finite(external.effort):
                raise ValueError("external torque must be 7 finite values")
            out = self.controller.step(q, dq, list(external.effort))
        except ValueError as exc:
            self.get_logger().error(f"cycle skipped: {exc}", throttle_duration_sec=1.0)
            return
        stamp = state.header.stamp
        self.command.header.stamp = stamp
        self.command.effort = out.torque.tolist()
        self.pub_command.publish(self.command)
        self.swivel.header.stamp = stamp
        self.swivel.position, self.swivel.velocity, self.swivel.effort = [out.psi], [out.psi_dot], [out.force]
        self.pub_swivel.publish(self.swivel)
        names = ["working_min", "working_max"]
        values = [out.limits[0], out.limits[1]]
        for index, (lo, hi) in enumerate(out.feasible):
            names += [f"feasible_min_{index}", f"feasible_max_{index}"]
            values += [lo, hi]
        self.limits.header.stamp = stamp
        self.limits.name, self.limits.position = names, values
        self.pub_limits.publish(self.limits)


def main(args: list[str] | None = None) -> int:
    return spin_nodes([NullspaceControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
