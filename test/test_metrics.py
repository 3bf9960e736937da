"""Eq. 15, 16, 17 on data with known errors."""

import numpy as np
import pytest

from rcm_surgery.core.metrics import rcm_error, rcm_rmse, tool_tip_rmse


def test_known_rmse_values():
    desired = np.zeros((4, 3))
    actual = np.array([[0.001, 0, 0], [0, 0.002, 0], [0, 0, -0.002], [0.0, 0.0, 0.001]])
    assert tool_tip_rmse(actual, desired) == pytest.approx(np.sqrt((1 + 4 + 4 + 1) / 4) * 1e-3, abs=1e-15)
    assert rcm_rmse([0.003, 0.004]) == pytest.approx(np.sqrt(12.5) * 1e-3, abs=1e-15)


def test_rcm_errors_vectorised():
    tips = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    axes = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(rcm_error([0.003, 0.004, 0.1], tips, axes), [0.005, np.hypot(0.004, 0.1)])


def test_bad_input():
    with pytest.raises(ValueError, match="actual"):
        tool_tip_rmse(np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="errors"):
        rcm_rmse([])
    with pytest.raises(ValueError, match="errors"):
        rcm_rmse([np.nan])
