"""minimal_controller: the smallest FRI client; answers every state with zero task and null-space torques.

For testing and benchmarking the driver (scripts/bench_driver.py): in operative mode the
robot then only gets its own gravity/Coriolis compensation. ``streams`` chooses which of
the two command topics it answers.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import JointState

from rcm_surgery.nodes.common import CYCLE_QOS, ParameterSpec, ValidatedParameters, spin_nodes

STREAMS = ("task_torque", "nullspace_torque")


def _streams(value: list[str], _: dict) -> str | None:
    unknown = [v for v in value if v not in STREAMS]
    return f"unknown streams {unknown}" if unknown else None


class MinimalController(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("minimal_controller", **kwargs)
        self.params = ValidatedParameters(
            self, (ParameterSpec("streams", list(STREAMS), "command topics to answer", check=_streams),), self._apply
        )
        self.publishers_ = {
            name: self.create_publisher(JointState, f"/lwr/command/{name}", CYCLE_QOS) for name in STREAMS
        }
        self.active = list(self.params["streams"])
        self.command = JointState()  # reused: building rclpy messages costs ~15 us
        self.create_subscription(JointState, "/lwr/joint_states", self._on_state, CYCLE_QOS)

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
