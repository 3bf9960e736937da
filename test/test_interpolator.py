"""Eq. 1-4: quintic interpolator with per-axis limits."""

import math

import numpy as np
import pytest

from rcm_surgery.core.interpolator import motion_time, plan_segment, quintic_profile


def _random_distance(rng: np.random.Generator) -> np.ndarray:
    h = rng.uniform(-0.3, 0.3, 3)
    h[rng.random(3) < 0.25] = 0.0  # zero components on some axes
    return h


def test_profile_boundary_conditions():
    assert quintic_profile(0.0) == (0.0, 0.0, 0.0)
    sigma, dsigma, ddsigma = quintic_profile(1.0)
    assert sigma == pytest.approx(1.0, abs=1e-15)
    assert dsigma == pytest.approx(0.0, abs=1e-12) and ddsigma == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_segments_meet_eq3_and_respect_limits(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        start = rng.uniform(-0.5, 0.5, 3)
        h = _random_distance(rng)
        v_max = rng.uniform(0.05, 0.5, 3)
        a_max = rng.uniform(0.05, 0.5, 3)
        t0 = rng.uniform(0.0, 10.0)
        seg = plan_segment(start, start + h, t0, v_max, a_max)
        p0, v0, acc0 = seg.sample(t0)
        p1, v1, acc1 = seg.sample(seg.t_end)
        np.testing.assert_allclose(p0, start, atol=1e-15)
        np.testing.assert_allclose(p1, start + h, atol=1e-12)
        for vector in (v0, acc0, v1, acc1):
            np.testing.assert_allclose(vector, 0.0, atol=1e-9)
        if seg.duration == 0.0:
            assert np.all(h == 0.0)
            continue
        times = np.linspace(t0, seg.t_end, 2001)
        samples = [seg.sample(t) for t in times]
        vel = np.abs(np.array([s[1] for s in samples]))
        acc = np.abs(np.array([s[2] for s in samples]))
        assert np.all(vel <= v_max * (1 + 1e-9)), "velocity limit exceeded"
        assert np.all(acc <= a_max * (1 + 1e-9)), "acceleration limit exceeded"
        # Eq. 4 picks the shortest admissible T: some axis reaches its limit (analytically).
        peak_v = 15.0 / 8.0 * np.abs(h) / seg.duration
        peak_a = 10.0 * math.sqrt(3.0) / 3.0 * np.abs(h) / seg.duration**2
        assert max(np.max(peak_v / v_max), np.max(peak_a / a_max)) == pytest.approx(1.0, rel=1e-12)
        # The path is the straight line from start to goal (Eq. 3, X = X_P0 + H sigma).
        positions = np.array([s[0] for s in samples])
        offsets = positions - start
        cross = np.cross(offsets, h)
        assert np.max(np.linalg.norm(cross, axis=1)) < 1e-12


def test_motion_time_uses_absolute_distance():
    v, a = np.full(3, 0.3), np.full(3, 0.3)
    assert motion_time([-0.1, 0.0, 0.0], v, a) == motion_time([0.1, 0.0, 0.0], v, a) > 0.0
    assert motion_time(np.zeros(3), v, a) == 0.0


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (([np.nan, 0, 0], [0.3] * 3, [0.3] * 3), "distance"),
        (([0.1, 0, 0], [0.3, 0.3], [0.3] * 3), "max_velocity"),
        (([0.1, 0, 0], [0.3] * 3, [0.3, -1.0, 0.3]), "max_acceleration"),
        (([0.1, 0, 0], [0.3, np.inf, 0.3], [0.3] * 3), "max_velocity"),
    ],
)
def test_bad_input_names_the_argument(args, name):
    with pytest.raises(ValueError, match=name):
        motion_time(*args)
