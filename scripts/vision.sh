#!/usr/bin/env bash
# Start vision with config/vision.yaml; extra arguments go to the node.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" vision "$@"
