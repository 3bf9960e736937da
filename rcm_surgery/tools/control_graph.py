"""control_graph: several of the package's nodes in one process on one executor (composition).

    control_graph [--nodes robot_driver,trajectory_generator,...] --ros-args --params-file ...

The same node classes as the separate executables; running them together removes the
inter-process DDS hops from the control cycle (docs/architecture.md, "Composition"). Default:
the driver, the three controllers and the operator. Give each node's parameter file with
--params-file.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from rcm_surgery.ros.process import ProcessNode, spin_nodes


def _factories() -> dict[str, Callable[[], ProcessNode]]:
    from rcm_surgery.nodes.impedance_controller import ImpedanceControllerNode
    from rcm_surgery.nodes.minimal_controller import MinimalController
    from rcm_surgery.nodes.nullspace_controller import NullspaceControllerNode
    from rcm_surgery.nodes.operator import OperatorNode
    from rcm_surgery.nodes.robot_driver import RobotDriver
    from rcm_surgery.nodes.trajectory_generator import TrajectoryGeneratorNode

    return {
        "robot_driver": RobotDriver,
        "trajectory_generator": TrajectoryGeneratorNode,
        "impedance_controller": ImpedanceControllerNode,
        "nullspace_controller": NullspaceControllerNode,
        "operator": OperatorNode,
        "minimal_controller": MinimalController,
    }


# The control graph: the driver, the three controllers and the operator (the default of --nodes).
CONTROL_NODES = ("robot_driver", "trajectory_generator", "impedance_controller", "nullspace_controller", "operator")
DEFAULT_NODES = ",".join(CONTROL_NODES)
# The realtime-critical nodes, like the paper's OROCOS components next to the FRI server: composed, the
# critical path crosses no process boundary (the other control nodes compute one cycle ahead).
CONTROL_BOX = ("robot_driver", "impedance_controller", "nullspace_controller")


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if args is None else args)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    parser = argparse.ArgumentParser(prog="control_graph", description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", default=DEFAULT_NODES, help=f"comma-separated node names (default {DEFAULT_NODES})")
    options = parser.parse_args(argv[:split])
    available = _factories()
    names = [n.strip() for n in options.nodes.split(",") if n.strip()]
    unknown = [n for n in names if n not in available]
    if unknown or not names:
        parser.error(f"unknown nodes {unknown}; available: {', '.join(available)}")
    return spin_nodes([available[n] for n in names], ["control_graph", *argv[split:]])


if __name__ == "__main__":
    raise SystemExit(main())
