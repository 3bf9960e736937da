"""Accuracy metrics of the experiments (Eq. 15, 16, 17)."""

from __future__ import annotations

import numpy as np

from rcm_surgery.core.validation import finite_array


def tool_tip_rmse(actual: object, desired: object) -> float:
    """Eq. 15: RMSE_XP = sqrt( sum_i |X_P,i - X_Pd,i|^2 / k ) over k samples (m).

    ``actual`` and ``desired`` are (k, 3) tool-tip positions.
    """
    actual = finite_array(actual, "actual")
    desired = finite_array(desired, "desired")
    if actual.ndim != 2 or actual.shape[1] != 3 or actual.shape != desired.shape or len(actual) == 0:
        raise ValueError(
            f"actual and desired must be equal non-empty (k, 3) arrays, got {actual.shape}, {desired.shape}"
        )
    return float(np.sqrt(np.mean(np.sum((actual - desired) ** 2, axis=1))))


def rcm_rmse(errors: object) -> float:
    """Eq. 17: RMSE_Pt = sqrt( sum_i |E_Pt,i|^2 / k ) over k RCM errors (Eq. 16), in m."""
    errors = finite_array(errors, "errors")
    if errors.ndim != 1 or len(errors) == 0:
        raise ValueError(f"errors must be a non-empty 1-D array, got shape {errors.shape}")
    return float(np.sqrt(np.mean(errors**2)))


def rcm_error(trocar: object, tips: object, tool_axes: object) -> float | np.ndarray:
    """Eq. 16: E_Pt = |(P_t - X_P) x u_c|, the distance (m) from the trocar to the tool axis.

    One sample (``tips`` and ``tool_axes`` 3-vectors) gives a float, k samples ((k, 3) arrays)
    an array of k errors. The axes are normalised here; a zero axis is refused.
    """
    trocar = finite_array(trocar, "trocar", (3,))
    tips = finite_array(tips, "tips")
    axes = finite_array(tool_axes, "tool_axes")
    single = tips.ndim == 1
    tips, axes = np.atleast_2d(tips), np.atleast_2d(axes)
    if tips.ndim != 2 or tips.shape[1] != 3 or axes.shape != tips.shape:
        raise ValueError(f"tips and tool_axes must be equal 3-vectors or (k, 3) arrays, got {tips.shape}, {axes.shape}")
    lengths = np.linalg.norm(axes, axis=1, keepdims=True)
    if np.any(lengths == 0.0):
        raise ValueError("tool_axis must not be zero")
    errors = np.linalg.norm(np.cross(trocar - tips, axes / lengths), axis=1)
    return float(errors[0]) if single else errors
