#!/usr/bin/env bash
# Start trajectory_generator with config/trajectory_generator.yaml; extra arguments go to the node.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" trajectory_generator "$@"
