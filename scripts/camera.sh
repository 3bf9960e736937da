#!/usr/bin/env bash
# Start camera with config/camera.yaml; extra arguments go to the node.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" camera "$@"
