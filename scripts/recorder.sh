#!/usr/bin/env bash
# Start the recorder with config/recorder.yaml; extra arguments go to the node
# (e.g. scripts/recorder.sh --ros-args -p output:=runs/exp1_{stamp} -p image_rate_hz:=1.0).
# run_node.sh sources env.sh and uses `ros2 run` when ROS 2 provides it, else the venv's executable.
exec "$(dirname "${BASH_SOURCE[0]}")/run_node.sh" recorder "$@"
