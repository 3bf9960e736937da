#!/usr/bin/env bash
# Start operator with config/operator.yaml; extra arguments go to the node.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" operator "$@"
