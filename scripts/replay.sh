#!/usr/bin/env bash
# Replay a bag with config/replay.yaml: scripts/replay.sh BAG [--ros-args -p rate:=2.0 ...].
# A first argument that is not an option is the bag (-p bag:=BAG); other arguments go to the node.
# run_node.sh sources env.sh and uses `ros2 run` when ROS 2 provides it, else the venv's executable.
here="$(dirname "${BASH_SOURCE[0]}")"
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then
  bag="$1"; shift
  if [ "${1:-}" = "--ros-args" ]; then shift; fi
  set -- -p "bag:=$bag" "$@"
fi
exec "$here/run_node.sh" replay "$@"
