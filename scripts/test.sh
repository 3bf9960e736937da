#!/usr/bin/env bash
# The test suite: sets up the environment on first use, then runs pytest.
# Extra arguments go to pytest (e.g. scripts/test.sh -k swivel).
set -euo pipefail
here="$(dirname "${BASH_SOURCE[0]}")"
"$here/setup.sh"
. "$here/env.sh"
cd "$RCM_ROOT"
exec python -m pytest "$@"
