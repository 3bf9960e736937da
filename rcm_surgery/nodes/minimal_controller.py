"""minimal_controller: the smallest FRI client; answers every state with zero task and null-space torques.

For testing and benchmarking the driver (scripts/bench_driver.py): in operative mode the
robot then only gets its own gravity/Coriolis compensation. ``streams`` chooses which of
the two command topics it answers.
"""

from __future__ import annotations

from typing import Any

from sensor_msgs.msg import JointState

from rcm_surgery.ros import interfaces as io
from rcm_surgery.ros.parameters import ParameterSpec, ValidatedParameters, subset_of
from rcm_surgery.ros.process import ProcessNode, spin_nodes

STREAMS = {"task_torque": io.TASK_TORQUE, "nullspace_torque": io.NULLSPACE_TORQUE}


class MinimalController(ProcessNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("minimal_controller", **kwargs)
        self.params = ValidatedParameters(
            self,
            (ParameterSpec("streams", list(STREAMS), "command topics to answer", check=subset_of(STREAMS)),),
            self._apply,
        )
        self.publishers_ = {name: io.publisher(self, topic) for name, topic in STREAMS.items()}
        self.active = list(self.params["streams"])
        self.command = JointState()  # reused: building rclpy messages costs ~15 us
        io.subscription(self, io.JOINT_STATES, self._on_state)

    def _apply(self, changed: dict[str, Any]) -> None:
        self.active = list(changed.get("streams", self.active))

    def _on_state(self, state: JointState) -> None:
        command = self.command
        if len(command.name) != len(state.name):
            command.name, command.effort = state.name, [0.0] * len(state.name)
        command.header.stamp = state.header.stamp
        for name in self.active:
            self.publishers_[name].publish(command)


def main(args: list[str] | None = None) -> int:
    return spin_nodes([MinimalController], args)


if __name__ == "__main__":
    raise SystemExit(main())
