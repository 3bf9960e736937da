"""minimal_controller: the smallest FRI client; answers every state with zero task and null-space torques.

For testing and benchmarking the driver (scripts/bench_driver.py, test/test_robot_driver.py): in
operative mode the robot then only gets its own gravity/Coriolis compensation. ``streams``
chooses which of the two command topics it answers; ``answer_delay`` makes it a deliberately slow
controller, and ``newest_only`` makes it answer the newest state only, as a real one that cannot
keep up would.
"""

from __future__ import annotations

import time
from typing import Any

from rcm_surgery.core.robot_model import RobotModel
from rcm_surgery.ros import cdr
from rcm_surgery.ros import interfaces as io
from rcm_surgery.ros.parameters import ParameterSpec, ValidatedParameters, subset_of
from rcm_surgery.ros.process import ProcessNode, spin_nodes

STREAMS = {"task_torque": io.TASK_TORQUE, "nullspace_torque": io.NULLSPACE_TORQUE}
PARAMETERS = (
    ParameterSpec("streams", list(STREAMS), "command topics to answer", check=subset_of(STREAMS)),
    ParameterSpec(
        "answer_delay", 0.0, "wall s spent before each answer: a deliberately slow controller", low=0.0, high=10.0
    ),
    ParameterSpec(
        "newest_only",
        False,
        "take the newest state only (best effort, depth 1), as a slow controller would",
        read_only=True,
    ),
)


class MinimalController(ProcessNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("minimal_controller", **kwargs)
        self.params = ValidatedParameters(self, PARAMETERS, self._apply)
        names = RobotModel().joint_names
        self.publishers_ = {name: io.publisher(self, topic) for name, topic in STREAMS.items()}
        self.active = list(self.params["streams"])
        self._zero = [0.0] * len(names)
        self._encode = cdr.JointStateEncoder(names).encode
        qos = io.NEWEST_QOS if self.params["newest_only"] else None
        io.subscription(self, io.JOINT_STATES, self._on_state, qos, raw=True)

    def _apply(self, changed: dict[str, Any]) -> None:
        self.active = list(changed.get("streams", self.active))

    def _on_state(self, data: bytes) -> None:
        delay = self.params["answer_delay"]
        if delay > 0.0:
            time.sleep(delay)
        command = self._encode(cdr.stamp_ns(data), effort=self._zero)
        for name in self.active:
            self.publishers_[name].publish(command)


def main(args: list[str] | None = None) -> int:
    return spin_nodes([MinimalController], args)


if __name__ == "__main__":
    raise SystemExit(main())
