#!/usr/bin/env bash
# Create the project's virtual environment if needed and install rcm_surgery with its
# pinned requirements. Re-running is cheap: nothing is reinstalled unless a requirements
# file changed. On a machine with ROS 2 Jazzy sourced (ROS_DISTRO=jazzy), the system's
# rclpy and messages are used and the PyPI ROS wheels are skipped.
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$RCM_ROOT"

PYTHON="${PYTHON:-python3}"
# Node scripts started together on a fresh clone: one sets up, the others wait for it.
if command -v flock >/dev/null 2>&1; then
  mkdir -p "$(dirname "$RCM_VENV")"
  exec 9>"$RCM_VENV.lock"
  flock 9
fi
stamp="$RCM_VENV/.rcm_requirements.sha256"
want="$(cat requirements.txt requirements-dev.txt setup.py | sha256sum | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ] && [ -x "$RCM_VENV/bin/python" ]; then
  exit 0
fi

system_ros=0
if [ "${ROS_DISTRO:-}" = "jazzy" ] && "$PYTHON" -c "import rclpy" 2>/dev/null; then
  system_ros=1
fi
if [ ! -x "$RCM_VENV/bin/python" ]; then
  echo "setup: creating $RCM_VENV"
  if [ "$system_ros" = 1 ]; then
    "$PYTHON" -m venv --system-site-packages "$RCM_VENV"
  else
    "$PYTHON" -m venv "$RCM_VENV"
  fi
fi
# shellcheck disable=SC1091
. "$RCM_VENV/bin/activate"
echo "setup: installing requirements (about a minute on first use)"
python -m pip install -qq --upgrade pip
if [ "$system_ros" = 1 ]; then
  grep -v '^ros-jazzy-' requirements.txt > "$RCM_VENV/requirements-noros.txt"
  sed 's#-r requirements.txt#-r '"$RCM_VENV"'/requirements-noros.txt#' requirements-dev.txt > "$RCM_VENV/requirements-dev-noros.txt"
  python -m pip install -qq -r "$RCM_VENV/requirements-dev-noros.txt"
else
  python -m pip install -qq -r requirements-dev.txt
fi
python -m pip install -qq --no-deps -e .
echo "$want" > "$stamp"
echo "setup: done"
