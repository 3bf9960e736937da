"""Input checks shared by the core: bad input raises a ValueError naming the argument."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

_EYE3 = np.eye(3)
# Waypoints of a path or task at most: beyond, it is refused (its memory, and a reachability check of each).
MAX_WAYPOINTS = 1_000_000


def finite_array(value: object, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float array, raising ValueError if it is non-finite or mis-shaped."""
    if type(value) is np.ndarray and value.dtype == np.float64:  # hot path: no conversion
        array = value
    else:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: an int beyond float range
            raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    # Any NaN or inf makes the sum non-finite; a finite sum proves every entry finite.
    if not math.isfinite(array.sum()) and not np.isfinite(array).all():
        raise ValueError(f"{name} contains NaN or inf: {array}")
    return array


def finite_scalar(value: object, name: str) -> float:
    """Return ``value`` as a float, raising ValueError if it is not a finite number."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number}")
    return number


def positive_array(value: object, name: str, size: int) -> np.ndarray:
    """A finite vector of ``size`` strictly positive entries (gains, limits)."""
    array = finite_array(value, name, (size,))
    if np.any(array <= 0.0):
        raise ValueError(f"{name} must be strictly positive, got {array}")
    return array


def non_negative_array(value: object, name: str, size: int) -> np.ndarray:
    """A finite vector of ``size`` non-negative entries (damping, stiffness)."""
    array = finite_array(value, name, (size,))
    if np.any(array < 0.0):
        raise ValueError(f"{name} must be non-negative, got {array}")
    return array


def rotation_matrix(value: object, name: str, tolerance: float = 1e-6) -> np.ndarray:
    """A finite 3x3 proper rotation matrix (orthonormal, det +1) within ``tolerance``."""
    matrix = finite_array(value, name, (3, 3))
    if np.abs(matrix.T @ matrix - _EYE3).max() > tolerance or np.linalg.det(matrix) < 0.0:
        raise ValueError(f"{name} is not a rotation matrix: {matrix.tolist()}")
    return matrix


def names_match(names: Iterable[str], expected: Iterable[str], name: str) -> None:
    """Raise ValueError unless ``names`` equals ``expected`` element by element."""
    got, want = list(names), list(expected)
    if got != want:
        raise ValueError(f"{name} must be {want}, got {got}")
