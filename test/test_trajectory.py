"""The trajectory generator's path check: reachability of every waypoint before a path starts."""

import numpy as np
import pytest

from rcm_surgery.core.swivel_ik import ArmConfiguration, inverse_kinematics
from rcm_surgery.core.task_paths import task_path
from rcm_surgery.core.trajectory import PathCheck, TrajectoryGenerator
from rcm_surgery.scenario.experiment import task_specs
from rcm_surgery.scenario.scene import load_scene
from rcm_surgery.sim.initial_pose import initial_configuration


@pytest.fixture(scope="module")
def at_trocar(robot):
    """The Experiment 2 start: the tool tip at the incision, the tool along the Experiment 1 axis."""
    q0 = initial_configuration(robot, [0.0], [-0.4502, 0.3633, 0.2081], [3.0529, -0.1727, 2.5618], 0.0, [1, -1, 1])
    rotation = robot.compute(q0, dynamics=False).tip_rotation
    q = inverse_kinematics(robot, load_scene().incision, rotation, 0.0, ArmConfiguration.of(q0))
    return robot.compute(q, dynamics=False)


def _generator(robot, state):
    generator = TrajectoryGenerator(robot)
    generator.register_trocar(state)
    generator.track(state, 0.0)
    return generator


def _semicircle():
    return task_path(task_specs()["semicircle"], 1, load_scene().board_pose)


def test_path_checked_in_slices_passes_like_all_at_once(robot, at_trocar):
    generator = _generator(robot, at_trocar)
    points = _semicircle()
    sliced = PathCheck(generator, points)
    slices = 0
    while not sliced.done:
        assert sliced.advance(at_trocar, 2) is None
        slices += 1
    assert slices == (len(points) + 1) // 2
    assert PathCheck(generator, points).advance(at_trocar) is None


def test_unreachable_waypoint_is_refused_with_its_index_in_slices_and_at_once(robot, at_trocar):
    generator = _generator(robot, at_trocar)
    points = _semicircle()
    bad = len(points) - 3
    points[bad] = generator.trocar + np.array([0.0, 0.0, -0.5])  # 0.5 m deep: beyond max_insertion
    sliced = PathCheck(generator, points)
    reasons = [sliced.advance(at_trocar, 2) for _ in range((len(points) + 1) // 2)]
    refused = [r for r in reasons if r is not None]
    assert refused and refused[0].startswith(f"waypoint {bad}: insertion depth")
    assert not sliced.done
    with pytest.raises(ValueError, match=f"waypoint {bad}: insertion depth"):
        generator.set_path(points, 0.0, at_trocar)  # unchecked: set_path checks every waypoint itself
    assert generator.pending_waypoints == 0  # nothing was queued: the robot does not move


def test_path_of_wrong_shape_or_not_finite_is_refused(robot, at_trocar):
    generator = _generator(robot, at_trocar)
    with pytest.raises(ValueError, match="non-empty"):
        PathCheck(generator, np.zeros((0, 3)))
    with pytest.raises(ValueError):
        PathCheck(generator, np.array([[0.1, 0.2, np.nan]]))
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        generator.set_path(np.zeros((4, 2)), 0.0, at_trocar, checked=True)
