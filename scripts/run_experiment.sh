#!/usr/bin/env bash
# The main job: run one of the paper's experiments in simulation, record it, analyse it.
#
#   scripts/run_experiment.sh [NAME] [--short] [--profile ideal|realistic] [--composed] [--realtime]
#                             [--calibration FILE] [--list] [--help]
#
# Sets up the environment on first use, then runs rcm_surgery.tools.run_experiment, which starts
# every node through its script in scripts/, records, shows progress, stops every process it
# started (also on Ctrl-C) and analyses the bag (docs/architecture.md, "The main job").
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$here/setup.sh"
. "$here/env.sh"
cd "$RCM_ROOT"
exec "$RCM_VENV/bin/python" -m rcm_surgery.tools.run_experiment "$@"
