#!/usr/bin/env bash
# Start nullspace_controller with config/nullspace_controller.yaml; extra arguments go to the node.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" nullspace_controller "$@"
