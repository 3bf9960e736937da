#!/usr/bin/env bash
# The main job: run one of the paper's experiments in simulation, record it, analyse it.
#
#   scripts/run_experiment.sh [NAME] [--short] [--profile ideal|realistic] [--composed]
#                             [--calibration FILE] [--list]
#
# NAME: an experiment of config/experiments (default experiment2: the three tasks of Table II;
# experiment1: Table I). --short runs NAME_short. Starts every node through its own script in
# scripts/, records everything to a rosbag2 MCAP bag, shows progress, stops all processes
# (also on Ctrl-C), analyses the bag and prints the tables. Leaves runs/<name>-<stamp>/ with
# the bag, the report, the figures and the parameters used. Experiments whose task path comes
# from the vision node first calibrate the board and camera to the robot (calibrator: the tool
# tip touches four board corners), unless --calibration reuses an earlier calibration.yaml.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh"
. "$here/env.sh"
cd "$RCM_ROOT"

name=experiment2 short=0 profile=realistic composed=0 calibration=""
while [ $# -gt 0 ]; do
  case "$1" in
    --list)
      for f in config/experiments/*.yaml; do
        printf '%-22s %s\n' "$(basename "$f" .yaml)" "$(sed -n 's/^description: //p' "$f")"
      done
      exit 0 ;;
    --short) short=1 ;;
    --profile) profile="$2"; shift ;;
    --composed) composed=1 ;;
    --calibration) calibration="$(realpath "$2")"; shift ;;
    -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "run_experiment: unknown option $1" >&2; exit 2 ;;
    *) name="$1" ;;
  esac
  shift
done
[ "$short" = 1 ] && name="${name}_short"
experiment="config/experiments/$name.yaml"
[ -f "$experiment" ] || { echo "run_experiment: no experiment $name (see --list)" >&2; exit 2; }
[ -f "config/profiles/$profile.yaml" ] || { echo "run_experiment: no profile $profile" >&2; exit 2; }

run="runs/$name-$(date +%Y%m%d-%H%M%S)"
mkdir -p "$run/logs" "$run/parameters"
cp "$experiment" "$run/experiment.yaml"
cp config/scene.yaml "$run/scene.yaml"
cp config/*.yaml "config/profiles/$profile.yaml" "$run/parameters/"
# Our own DDS domain unless the caller chose one; discovery stays on this host (env.sh).
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 100 + RANDOM % 100 ))}"
echo "run_experiment: $name, profile $profile, domain $ROS_DOMAIN_ID -> $run"

pids=()
cleanup() {
  local pid
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
  done
  pids=()
}
trap 'cleanup; echo "run_experiment: interrupted" >&2; exit 130' INT TERM
trap cleanup EXIT

start() {  # start LOG SCRIPT ARGS...: a node in the background, its PID remembered
  local log="$1"; shift
  "$@" >"$run/logs/$log.log" 2>&1 &
  pids+=("$!")
}

vision=$(sed -n 's/^task_source: *\([a-z]*\).*/\1/p' "$experiment")
if [ "$vision" = vision ]; then
  if [ -n "$calibration" ]; then
    cp "$calibration" "$run/calibration.yaml"
  else
    echo "run_experiment: calibrating board and camera (the tool tip touches the board corners)"
    start calibration_driver "$here/robot_driver.sh" -p "profile:=$profile" -p "lockstep_inputs:=[operator_wrench]"
    start calibration_camera "$here/camera.sh"
    "$here/calibrator.sh" -p "output:=$run/calibration.yaml" >"$run/logs/calibrator.log" 2>&1 \
      || { echo "run_experiment: calibration failed; see $run/logs/calibrator.log" >&2; exit 1; }
    grep -E "residual|written" "$run/logs/calibrator.log" | sed 's/^.*\]: /  /'
    cleanup
  fi
fi

start recorder "$here/recorder.sh" -p "output:=$run/bag"
sleep 1
if [ "$composed" = 1 ]; then
  # One process, one executor: run_node.sh adds RCM_PARAMS_FILE, the other nodes' files follow.
  RCM_PARAMS_FILE=config/robot_driver.yaml start control_graph "$here/run_node.sh" control_graph \
    --params-file config/trajectory_generator.yaml --params-file config/impedance_controller.yaml \
    --params-file config/nullspace_controller.yaml --params-file config/operator.yaml \
    -p "robot_driver:profile:=$profile" -p "operator:experiment:=$name"
else
  start robot_driver "$here/robot_driver.sh" -p "profile:=$profile"
  start trajectory_generator "$here/trajectory_generator.sh"
  start impedance_controller "$here/impedance_controller.sh"
  start nullspace_controller "$here/nullspace_controller.sh"
  start operator "$here/operator.sh" -p "experiment:=$name"
fi
if [ "$vision" = vision ]; then
  start camera "$here/camera.sh"
  start vision "$here/vision.sh" -p "calibration:=$RCM_ROOT/$run/calibration.yaml"
fi
operator_pid="${pids[-1]}"
[ "$vision" = vision ] && operator_pid="${pids[-3]}"

"$RCM_VENV/bin/rcm-progress" --period 5 --timeout 3600 &
progress_pid=$!
pids+=("$progress_pid")
status=0
wait "$operator_pid" || status=$?
sleep 1
cleanup
trap - EXIT
if [ "$status" != 0 ]; then
  echo "run_experiment: the run failed (exit $status); logs in $run/logs" >&2
  tail -n 20 "$run/logs/operator.log" "$run/logs/control_graph.log" 2>/dev/null >&2 || true
  exit "$status"
fi
echo "run_experiment: analysing $run/bag"
"$RCM_VENV/bin/rcm-analyze" "$run/bag" --out "$run/analysis"
echo "run_experiment: done -> $run (report: $run/analysis/report.md)"
