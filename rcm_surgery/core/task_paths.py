"""Task paths of Experiment 2 (semicircle, "S", triangle), defined relative to the marker board.

Shapes live in a task plane parallel to the board: x, y along the board axes, z along the
board's z (into the board). ``waypoints`` returns them in the board frame; ``to_frame``
maps them into the robot base with a board pose (the simulator's truth for the operator,
the vision estimate for the vision node).
"""

from __future__ import annotations

import itertools
import math
import numbers
from dataclasses import dataclass

import numpy as np

from rcm_surgery.core.validation import MAX_WAYPOINTS, finite_array

SHAPES = ("semicircle", "s", "triangle")
MAX_SIZE = 1.0  # m: a task larger than this is beyond the arm's workspace


@dataclass(frozen=True)
class TaskSpec:
    """One task: shape, size (m), placement in the board frame, waypoint spacing, 3-D depth wave."""

    shape: str
    size: float  # semicircle radius, "S" height, triangle side (m)
    center: np.ndarray  # board frame (m)
    spacing: float = 0.004  # m between waypoints
    depth_amplitude: float = 0.0  # m, z variation along the curve (3-D task)
    repetitions: int = 1

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"unknown task shape {self.shape!r}: expected one of {SHAPES}")
        finite_array(self.center, "center", (3,))
        if not (
            0.0 < self.size <= MAX_SIZE
            and self.spacing > 0.0
            and math.isfinite(self.depth_amplitude)
            and isinstance(self.repetitions, numbers.Integral)
            and self.repetitions >= 1
        ):
            raise ValueError(
                f"task size must be in (0, {MAX_SIZE}] m, spacing positive, depth_amplitude finite, repetitions an "
                f"integer >= 1; got size {self.size}, spacing {self.spacing}, depth_amplitude {self.depth_amplitude}, "
                f"repetitions {self.repetitions!r}"
            )
        traversal = outline_length(self.shape, self.size) / self.spacing + 6.0  # waypoints of one, at most
        if self.repetitions > MAX_WAYPOINTS or traversal * self.repetitions > MAX_WAYPOINTS:
            raise ValueError(
                f"task of {self.repetitions} traversals of up to {traversal:.3g} waypoints (one every {self.spacing} "
                f"m) exceeds the maximum of {MAX_WAYPOINTS} waypoints"
            )


def outline_length(shape: str, size: float) -> float:
    """Length (m) of one traversal of ``shape_outline``'s curve."""
    return {"semicircle": (math.pi + 2.0) * size, "s": 0.75 * math.pi * size, "triangle": 3.0 * size}[shape]


def _polyline(corners: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ~``spacing`` along straight segments through ``corners`` (2-D)."""
    points = [corners[0]]
    for a, b in itertools.pairwise(corners):
        count = max(1, math.ceil(np.linalg.norm(b - a) / spacing))
        points += [a + (b - a) * (i / count) for i in range(1, count + 1)]
    return np.array(points)


def _arc(center: np.ndarray, radius: float, start: float, stop: float, spacing: float) -> np.ndarray:
    count = max(2, math.ceil(abs(stop - start) * radius / spacing))
    angles = np.linspace(start, stop, count + 1)
    return center + radius * np.column_stack((np.cos(angles), np.sin(angles)))


def shape_outline(shape: str, size: float, spacing: float) -> np.ndarray:
    """2-D waypoints of one traversal, centred on the origin."""
    if shape == "semicircle":  # arc then back along the diameter
        arc = _arc(np.zeros(2), size, 0.0, math.pi, spacing)
        return np.vstack((arc, _polyline(np.array([arc[-1], arc[0]]), spacing)[1:]))
    if shape == "s":  # two half circles of radius size/4, top one first
        r = size / 4.0
        top = _arc(np.array([0.0, r]), r, 0.0, 1.5 * math.pi, spacing)
        bottom = _arc(np.array([0.0, -r]), r, 0.5 * math.pi, -math.pi, spacing)
        return np.vstack((top, bottom[1:]))
    if shape == "triangle":
        angles = math.pi / 2.0 + np.array([0.0, 2.0, 4.0, 6.0]) * math.pi / 3.0
        corners = size / math.sqrt(3.0) * np.column_stack((np.cos(angles), np.sin(angles)))
        return _polyline(corners, spacing)
    raise ValueError(f"unknown task shape {shape!r}")


def waypoints(spec: TaskSpec) -> np.ndarray:
    """(n, 3) waypoints of the task in the board frame, repeated ``repetitions`` times."""
    outline = shape_outline(spec.shape, spec.size, spec.spacing)
    closed = np.linalg.norm(outline[0] - outline[-1]) < 1e-9
    loops = []
    for index in range(spec.repetitions):
        piece = outline if closed or index % 2 == 0 else outline[::-1]  # open shapes go back and forth
        loops.append(piece if index == 0 else piece[1:])
    flat = np.vstack(loops)
    arclength = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(flat, axis=0), axis=1))))
    depth = spec.depth_amplitude * np.sin(2.0 * math.pi * arclength / max(arclength[-1], 1e-9) * spec.repetitions)
    return spec.center + np.column_stack((flat, depth))


def to_frame(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """Points (n, 3) mapped by a 4x4 homogeneous transform."""
    return points @ transform[:3, :3].T + transform[:3, 3]


def task_path(spec: TaskSpec, repetitions: int, base_board: np.ndarray) -> np.ndarray:
    """(n, 3) waypoints of a task, traversed ``repetitions`` times, in the base frame for T_base_board."""
    spec = TaskSpec(spec.shape, spec.size, spec.center, spec.spacing, spec.depth_amplitude, int(repetitions))
    return to_frame(waypoints(spec), base_board)
