#!/usr/bin/env bash
# run_node.sh EXECUTABLE [ARGS...]: start a node of rcm_surgery with config/EXECUTABLE.yaml.
# Uses `ros2 run` when a ROS 2 installation provides it, else the executable installed in
# the project's venv. Extra arguments are ROS arguments, merged after the node's own file.
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exe="$1"; shift
params="${RCM_PARAMS_FILE:-$RCM_ROOT/config/$exe.yaml}"
# Arguments before a `--ros-args` are the executable's own (e.g. control_graph --nodes ...).
args=()
for a in "$@"; do
  if [ "$a" = "--ros-args" ]; then
    while [ "$1" != "--ros-args" ]; do args+=("$1"); shift; done
    shift; break
  fi
done
ros_args=(--ros-args --params-file "$params" "$@")
if command -v ros2 >/dev/null 2>&1 && ros2 pkg prefix rcm_surgery >/dev/null 2>&1; then
  exec ros2 run rcm_surgery "$exe" "${args[@]}" "${ros_args[@]}"
fi
exec "$RCM_VENV/bin/$exe" "${args[@]}" "${ros_args[@]}"
