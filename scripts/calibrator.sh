#!/usr/bin/env bash
# Start calibrator with config/calibrator.yaml; extra arguments go to the node.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" calibrator "$@"
