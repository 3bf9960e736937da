"""impedance_controller: the Cartesian compliance law of the surgical task (Eq. 9-10).

Cycle k: lwr/joint_states and lwr/desired_pose stamped k -> lwr/command/task_torque stamped k.
Parameters ``stiffness`` (K_x diagonal, N/m and N m/rad) and ``damping`` (D_x, N s/m and
N m s/rad), defaults the paper's; changes are validated and apply from the next cycle.
"""

from __future__ import annotations

from typing import Any

from rcm_surgery.core.impedance import PAPER_DAMPING, PAPER_STIFFNESS, CartesianImpedanceController
from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.ros import cdr
from rcm_surgery.ros import interfaces as io
from rcm_surgery.ros.messages import joint_state_view, pose_of, pose_view, state_arrays
from rcm_surgery.ros.pairing import StampPairing
from rcm_surgery.ros.parameters import INPUT_SYNCHRONIZATION, ParameterSpec, ValidatedParameters
from rcm_surgery.ros.process import ProcessNode, spin_nodes
from rcm_surgery.ros.realtime import REALTIME_PARAMETERS, configure_process

PARAMETERS = (
    INPUT_SYNCHRONIZATION,
    *REALTIME_PARAMETERS,
    ParameterSpec(
        "stiffness",
        list(PAPER_STIFFNESS),
        "K_x diagonal: x y z (N/m), rx ry rz (N m/rad)",
        low=0.0,
        high=20000.0,
        length=6,
    ),
    ParameterSpec(
        "damping",
        list(PAPER_DAMPING),
        "D_x diagonal: x y z (N s/m), rx ry rz (N m s/rad)",
        low=0.0,
        high=2000.0,
        length=6,
    ),
)


class ImpedanceControllerNode(ProcessNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("impedance_controller", **kwargs)
        self.params = ValidatedParameters(self, PARAMETERS, self._on_parameters)
        model = RobotModel()
        self.joint_names = tuple(model.joint_names)
        self.law = CartesianImpedanceController(model, self.params["stiffness"], self.params["damping"])
        self.pending_gains: dict[str, Any] = {}
        self._decoder = cdr.JointStateDecoder(self.joint_names)
        self._encode = cdr.JointStateEncoder(self.joint_names).encode
        self.pub = io.publisher(self, io.TASK_TORQUE)
        # Raw CDR in and out (ros.cdr); paired by stamp, decoded when the cycle runs.
        self.pairing = StampPairing(("state", "desired"), self._cycle, self.params["input_synchronization"])
        qos = io.cycle_qos(self.pairing.mode == "exact")
        io.subscription(
            self, io.JOINT_STATES, lambda data: self.pairing.add("state", cdr.stamp_ns(data), data), qos, raw=True
        )
        io.subscription(
            self, io.DESIRED_POSE, lambda data: self.pairing.add("desired", cdr.stamp_ns(data), data), qos, raw=True
        )
        configure_process(self.params["realtime_priority"], self.params["cpu_affinity"], self.get_logger())

    def _on_parameters(self, changed: dict[str, Any]) -> None:
        self.pending_gains.update(changed)  # applied at the start of the next cycle

    def _cycle(self, state: bytes, desired: bytes) -> None:
        if self.pending_gains:
            self.law.set_gains(self.params["stiffness"], self.params["damping"])
            self.pending_gains.clear()
        try:
            view = joint_state_view(state, self._decoder)
            q, dq = state_arrays(view)
            position, rotation = pose_of(pose_view(desired))
            torque, _ = self.law.step(q, dq, position, rotation, validate=False)  # checked just above
        except ValueError as exc:  # CdrError included
            self.get_logger().error(f"cycle skipped: {exc}", throttle_duration_sec=1.0)
            return  # no command: the driver's watchdog decides
        self.pub.publish(self._encode(view.stamp_ns, effort=torque))


def main(args: list[str] | None = None) -> int:
    return spin_nodes([ImpedanceControllerNode], args)


if __name__ == "__main__":
    raise SystemExit(main())
