"""Shared fixtures. ROS-based tests get their own DDS domain and stay on localhost."""

from __future__ import annotations

import numpy as np
import pytest

from rcm_surgery.core.robot_model import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


def random_configurations(robot: RobotModel, count: int, seed: int, margin: float = 0.0) -> np.ndarray:
    """Uniform joint configurations within the limits (shrunk by ``margin`` rad)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.limits.lower + margin, robot.limits.upper - margin, size=(count, robot.nq))
