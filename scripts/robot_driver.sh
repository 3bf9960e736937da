#!/usr/bin/env bash
# Start robot_driver with its parameter file; extra arguments go to the node
# (e.g. scripts/robot_driver.sh --ros-args -p profile:=realistic).
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" robot_driver "$@"
