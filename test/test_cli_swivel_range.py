"""rcm-swivel-range, run as the installed console script."""

import json
import math
import shutil
import subprocess

import numpy as np
import pytest

from rcm_surgery.core.swivel import swivel_angle

EXE = shutil.which("rcm-swivel-range")


def _run(*args):
    return subprocess.run([EXE, *map(str, args)], capture_output=True, text=True, timeout=60)


@pytest.fixture(autouse=True)
def _installed():
    assert EXE, "rcm-swivel-range is not installed (scripts/setup.sh installs the package)"


def test_prints_psi_and_sorted_intervals(robot):
    q = [0.3, 0.5, 0.1, -1.2, 0.2, 0.6, 0.1]
    result = _run(*q)
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    state = robot.compute(np.array(q), dynamics=False)
    assert data["psi"] == pytest.approx(swivel_angle(state.shoulder, state.elbow, state.wrist), abs=1e-12)
    flat = [e for interval in data["feasible"] for e in interval]
    assert flat == sorted(flat) and -math.pi <= flat[0] and flat[-1] <= math.pi
    assert any(lo <= data["psi"] <= hi for lo, hi in data["feasible"])


def test_other_limits_shrink_the_range():
    q = [0.3, 0.5, 0.1, -1.2, 0.2, 0.6, 0.1]
    wide = json.loads(_run(*q).stdout)["feasible"]
    narrow = _run(*q, "--limits-deg", 60, 120, 60, 120, 170, 120, 170)
    assert narrow.returncode == 0, narrow.stderr
    narrow = json.loads(narrow.stdout)["feasible"]
    width = lambda intervals: sum(hi - lo for lo, hi in intervals)  # noqa: E731
    assert width(narrow) < width(wide)
    pairs = _run(*q, "--limits-deg", *[x for _ in range(7) for x in (-100, 100)])
    assert pairs.returncode == 0, pairs.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((0.3, 0.5, 0.1, -1.2, 0.2, 0.6), "7 joint angles"),
        ((0.3, 0.5, 0.1, -1.2, 0.2, 0.6, "nan"), "finite"),
        ((0.3, 0.5, 0.1, -1.2, 0.2, 0.6, "abc"), "invalid"),
        ((0, 0, 0, 0, 0, 0, 0), "undefined"),
        ((0.3, 0.5, 0.1, -1.2, 0.2, 0.6, 0.1, "--limits-deg", 170, 120, 170, 60, 170, 120, 170), "unreachable"),
        ((0.3, 0.5, 0.1, -1.2, 0.2, 0.6, 0.1, "--limits-deg", 1, 2, 3), "7 or 14"),
    ],
)
def test_errors_are_one_line_and_nonzero(args, message):
    result = _run(*args)
    assert result.returncode != 0
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr
