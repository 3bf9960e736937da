"""Eq. 5-6 (corrected direction) and Eq. 16."""

import math

import numpy as np
import pytest

from rcm_surgery.core.geometry import skew
from rcm_surgery.core.metrics import rcm_error
from rcm_surgery.core.orientation import desired_tool_rotation, tool_alignment_rotation


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_tool_axis_passes_through_trocar_with_minimal_rotation():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        rotation = _random_rotation(rng)
        trocar = rng.uniform(-0.6, 0.6, 3)
        target = trocar + rng.normal(size=3) * rng.uniform(0.01, 0.2)
        desired = desired_tool_rotation(rotation, target, trocar)
        np.testing.assert_allclose(desired.T @ desired, np.eye(3), atol=1e-12)
        assert np.linalg.det(desired) == pytest.approx(1.0, abs=1e-12)
        axis = desired[:, 2]
        # The desired tool axis (through the target tip) passes through P_t ...
        assert np.linalg.norm(np.cross(trocar - target, axis)) < 1e-9
        # ... pointing from the trocar into the body (towards the tip).
        assert axis @ (target - trocar) > 0.0
        # Minimal: the rotation angle equals the angle between u and u_d, about u x u_d.
        u, u_d = rotation[:, 2], (target - trocar) / np.linalg.norm(target - trocar)
        delta = desired @ rotation.T
        angle = math.acos(np.clip((np.trace(delta) - 1.0) / 2.0, -1.0, 1.0))
        assert angle == pytest.approx(math.acos(np.clip(u @ u_d, -1, 1)), abs=1e-7)
        rotation_axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
        if np.linalg.norm(rotation_axis) > 1e-6:
            assert abs(rotation_axis @ u) < 1e-9 * max(1.0, np.linalg.norm(rotation_axis)) + 1e-9


def test_printed_eq5_rotates_the_wrong_way():
    """docs/reference.md section 7: Gamma from u_d x u (as printed) maps u_d onto u, not u onto u_d."""
    rng = np.random.default_rng(3)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    u_d = rng.normal(size=3)
    u_d /= np.linalg.norm(u_d)
    cross = np.cross(u_d, u)
    gamma = skew(cross / np.linalg.norm(cross))
    theta = math.atan2(np.linalg.norm(cross), u_d @ u)
    printed = np.eye(3) + gamma * math.sin(theta) + 2 * gamma @ gamma * math.sin(theta / 2) ** 2
    assert np.linalg.norm(printed @ u - u_d) > 1e-3
    np.testing.assert_allclose(printed @ u_d, u, atol=1e-12)
    np.testing.assert_allclose(tool_alignment_rotation(u, u_d) @ u, u_d, atol=1e-12)


def test_parallel_and_antiparallel_directions():
    z = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(tool_alignment_rotation(z, z), np.eye(3))
    flipped = tool_alignment_rotation(z, -z)
    np.testing.assert_allclose(flipped @ z, -z, atol=1e-12)
    assert np.linalg.det(flipped) == pytest.approx(1.0)


def test_rcm_error_is_distance_to_the_tool_axis():
    tip = np.array([0.1, 0.2, 0.3])
    axis = np.array([0.0, 0.0, -1.0])
    assert rcm_error(tip + [0.003, -0.004, 0.05], tip, axis) == pytest.approx(0.005, abs=1e-15)
    assert rcm_error(tip + 0.07 * axis, tip, 2 * axis) == pytest.approx(0.0, abs=1e-15)


def test_bad_input():
    with pytest.raises(ValueError, match="rotation"):
        desired_tool_rotation(np.ones((3, 3)), [0, 0, 0.1], [0, 0, 0])
    with pytest.raises(ValueError, match="desired_tip"):
        desired_tool_rotation(np.eye(3), [0, np.nan, 0.1], [0, 0, 0])
    with pytest.raises(ValueError, match="coincides"):
        desired_tool_rotation(np.eye(3), [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="trocar"):
        rcm_error([0, 0], [0, 0, 0], [0, 0, 1])
