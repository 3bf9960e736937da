"""scripts/compare_runs.py: bit-identical runs are found identical, a moved run is aligned at its operative switch."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from test_analysis import OPERATIVE, PERIOD, BagSpec, make_bag

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "compare_runs.py"
SHIFT = 29 * PERIOD  # 58 ms, as between the Experiment 2 runs of e5b57fa and this code


@pytest.fixture(scope="module")
def compare_runs():
    spec = importlib.util.spec_from_file_location("compare_runs", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _poses(start: int, count: int, offset: np.ndarray) -> dict[int, np.ndarray]:
    """A tool pose series moving 10 mm/s along x, positions + quaternion."""
    return {
        start + k * PERIOD: np.array([0.01 * k * PERIOD / 1e9, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) + offset
        for k in range(count)
    }


def test_two_bags_of_the_same_run_are_identical(compare_runs, tmp_path, monkeypatch, capsys):
    a, b = make_bag(tmp_path / "a"), make_bag(tmp_path / "b")
    result = compare_runs.compare(a, b)
    assert result["identical"] and result["topics"]["/lwr/tool_pose"]["common_stamps"] > 4000
    assert result["topics"]["/lwr/tool_pose"]["max_position_difference_m"] == 0.0
    aligned = compare_runs.compare(a, b, "operative")
    assert aligned["shift_b_s"] == 0.0 and aligned["identical"]
    assert aligned["topics"]["/lwr/tool_pose"]["common_stamps"] < result["topics"]["/lwr/tool_pose"]["common_stamps"]
    output = tmp_path / "out.json"
    monkeypatch.setattr(sys, "argv", ["compare_runs.py", str(a), str(b), "--output", str(output)])
    assert compare_runs.main() == 0
    assert json.loads(output.read_text())["identical"]
    capsys.readouterr()


def test_a_time_shifted_run_differs_at_equal_stamps_and_matches_once_aligned(compare_runs):
    zero = np.zeros(7)
    first = {"/lwr/tool_pose": _poses(OPERATIVE, 1000, zero)}
    moved = zero.copy()
    moved[1] = 1e-4  # 0.1 mm off in y
    second = {"/lwr/tool_pose": _poses(OPERATIVE - SHIFT, 1000, moved)}
    unaligned = compare_runs.compare_series(first, second)["topics"]["/lwr/tool_pose"]
    # at equal stamps the 58 ms shift of a 10 mm/s motion dominates: 0.58 mm
    assert unaligned["max_position_difference_m"] == pytest.approx(np.hypot(0.01 * SHIFT / 1e9, 1e-4))
    aligned = compare_runs.compare_series(first, second, SHIFT, OPERATIVE)["topics"]["/lwr/tool_pose"]
    assert aligned["common_stamps"] == 1000 and aligned["only_in_a"] == 0 and aligned["only_in_b"] == 0
    assert aligned["max_position_difference_m"] == pytest.approx(1e-4)
    assert aligned["median_abs_difference"] == pytest.approx(1e-4) and not aligned["identical"]


def test_align_needs_an_operative_switch(compare_runs, tmp_path):
    a = make_bag(tmp_path / "a")
    b = make_bag(tmp_path / "b", BagSpec(operative_event=False))
    with pytest.raises(SystemExit, match="no operative switch"):
        compare_runs.compare(a, b, "operative")
