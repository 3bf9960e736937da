"""Shared fixtures. ROS-based tests get their own DDS domain and stay on localhost."""

from __future__ import annotations

import numpy as np
import pytest

from rcm_surgery.core.robot_model import RobotModel
from ros_helpers import SPEED_FACTOR


def pytest_collection_modifyitems(config, items) -> None:
    """pytest-timeout's limit (pytest.ini) scaled by this machine's speed factor (ros_helpers)."""
    limit = float(config.getini("timeout") or 0) * SPEED_FACTOR
    for item in items:
        if limit and item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(limit))


def pytest_report_header(config) -> str:
    return f"speed factor {SPEED_FACTOR:.2f} (wall-clock limits scaled by it; reference loop 12 us = 1.0)"


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


def random_configurations(robot: RobotModel, count: int, seed: int, margin: float = 0.0) -> np.ndarray:
    """Uniform joint configurations within the limits (shrunk by ``margin`` rad)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.limits.lower + margin, robot.limits.upper - margin, size=(count, robot.nq))
