"""Feasible swivel range (Shimizu 2008) against dense sampling of the analytic IK."""

import math

import numpy as np
import pytest

from conftest import random_configurations
from rcm_surgery.core.feasible_swivel import SwivelLimits, containing_interval, feasible_swivel_intervals
from rcm_surgery.core.swivel import swivel_angle, swivel_singular
from rcm_surgery.core.swivel_ik import state_parameterization

SAMPLES = 3600
SPACING = 2 * math.pi / SAMPLES
TOLERANCE = 2 * SPACING


def _dense(param, limits):
    """Every one of SAMPLES swivel angles checked against all joint limits."""
    psi = -math.pi + (np.arange(SAMPLES) + 0.5) * SPACING
    return psi, limits.within(param.joints(psi))


def _check_against_dense(intervals, psi, feasible, param, limits):
    # Features narrower than the sampling resolves are checked locally with the full IK:
    # a narrow interval is feasible inside, a narrow gap infeasible at its middle.
    for k, (lo, hi) in enumerate(intervals):
        if hi - lo < 2 * TOLERANCE:
            assert limits.within(param.joints(np.linspace(lo, hi, 9)[1:-1])).all()
        if k > 0 and lo - intervals[k - 1][1] < 2 * TOLERANCE:
            assert not limits.within(param.joints(0.5 * (lo + intervals[k - 1][1])))
    ends = np.array([e for interval in intervals for e in interval])
    inside = np.zeros(len(psi), bool)
    for lo, hi in intervals:
        inside |= (psi >= lo) & (psi <= hi)
    near_end = np.zeros(len(psi), bool)
    if len(ends):
        near_end = np.min(np.abs(psi[:, None] - ends[None, :]), axis=1) < TOLERANCE
    # No interval missed or invented: every sample away from an interval end agrees.
    mismatch = (inside != feasible) & ~near_end
    assert not mismatch.any(), f"disagreement at psi = {psi[mismatch][:5]}"
    # Every interval end lies within two spacings of a sampled transition (or of +-pi),
    # except the ends of gaps narrower than the sampling can resolve.
    transitions = np.concatenate((psi[1:][feasible[1:] != feasible[:-1]] - SPACING / 2, [-math.pi, math.pi]))
    for k, (lo, hi) in enumerate(intervals):
        gap_before = lo - intervals[k - 1][1] if k > 0 else math.inf
        gap_after = intervals[k + 1][0] - hi if k + 1 < len(intervals) else math.inf
        if hi - lo < TOLERANCE:
            continue
        if gap_before > TOLERANCE:
            assert np.min(np.abs(transitions - lo)) < TOLERANCE, f"start {lo} of {intervals}"
        if gap_after > TOLERANCE:
            assert np.min(np.abs(transitions - hi)) < TOLERANCE, f"end {hi} of {intervals}"


def test_feasible_range_matches_dense_sampling(robot):
    limits = SwivelLimits(robot.limits.lower, robot.limits.upper)
    multi = 0
    poses = 0
    for q in random_configurations(robot, 600, seed=21):
        state = robot.compute(q, dynamics=False)
        param = state_parameterization(robot, state)
        intervals = feasible_swivel_intervals(param, limits)
        psi, feasible = _dense(param, limits)
        _check_against_dense(intervals, psi, feasible, param, limits)
        # Sorted, disjoint, inside [-pi, pi]; the configuration's own psi is feasible.
        flat = [e for interval in intervals for e in interval]
        assert flat == sorted(flat) and flat[0] >= -math.pi and flat[-1] <= math.pi
        if not swivel_singular(state.shoulder, state.elbow, state.wrist):
            assert containing_interval(intervals, swivel_angle(state.shoulder, state.elbow, state.wrist)) is not None
        multi += len(intervals) > 1
        poses += 1
    assert poses >= 500
    assert multi >= 100, "multi-interval cases must be exercised"


def test_other_limits_and_asymmetric_limits(robot):
    lower = np.radians([-170, -120, -170, -120, -170, -120, -170])
    for scale, seed in ((0.6, 31), (0.85, 32)):
        limits = SwivelLimits(lower * scale, -lower * scale * np.array([1, 0.8, 1, 1, 0.7, 1, 0.9]))
        for q in random_configurations(robot, 150, seed=seed):
            param = state_parameterization(robot, robot.compute(q, dynamics=False))
            intervals = feasible_swivel_intervals(param, limits)
            psi, feasible = _dense(param, limits)
            if intervals:
                _check_against_dense(intervals, psi, feasible, param, limits)
            else:
                assert not feasible.any()


def test_elbow_outside_limits_gives_empty_range(robot):
    q = np.array([0.1, 0.5, 0.2, -1.5, 0.3, 0.4, 0.1])
    limits = SwivelLimits(robot.limits.lower, np.where(np.arange(7) == 3, 1.0, robot.limits.upper))
    limits_tight = SwivelLimits(np.where(np.arange(7) == 3, -1.0, robot.limits.lower), robot.limits.upper)
    param = state_parameterization(robot, robot.compute(q, dynamics=False))
    assert feasible_swivel_intervals(param, limits) != []
    assert feasible_swivel_intervals(param, limits_tight) == []


def test_containing_interval_joins_across_pi():
    intervals = [(-math.pi, -2.5), (-1.0, 1.0), (2.8, math.pi)]
    assert containing_interval(intervals, 0.5) == (-1.0, 1.0)
    lo, hi = containing_interval(intervals, 3.0)
    assert lo == 2.8 and hi == pytest.approx(-2.5 + 2 * math.pi)
    lo, hi = containing_interval(intervals, -2.9)
    assert lo == pytest.approx(2.8 - 2 * math.pi) and hi == -2.5
    assert containing_interval(intervals, 2.0) is None


def test_invalid_limits():
    with pytest.raises(ValueError, match="lower"):
        SwivelLimits(np.ones(7), np.zeros(7))
    with pytest.raises(ValueError, match="upper"):
        SwivelLimits(np.zeros(7), np.ones(6))
