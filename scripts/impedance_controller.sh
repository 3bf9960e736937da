#!/usr/bin/env bash
# Start impedance_controller with config/impedance_controller.yaml; extra arguments go to the node.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" impedance_controller "$@"
