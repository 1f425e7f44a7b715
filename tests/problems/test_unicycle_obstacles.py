"""The unicycle obstacles plugin against its known answer, re-integrated by SciPy."""

from __future__ import annotations

import numpy as np

from problems import unicycle_obstacles
from tests.conftest import assert_reintegration_matches, solve_registered


def test_unicycle_avoids_both_obstacles() -> None:
    problem, result = solve_registered("unicycle_obstacles")
    assert result.converged, result.message
    for (cx, cy), r in unicycle_obstacles.OBSTACLES:
        dist = np.hypot(result.X[:, 0] - cx, result.X[:, 1] - cy)
        assert np.all(dist >= r * (1 - 1e-6)), f"a node is inside the obstacle at ({cx}, {cy})"
    np.testing.assert_allclose(result.X[-1], [10.0, 0.0, 0.0], atol=1e-8)
    assert result.tf >= 10.0  # no faster than the straight line at full speed
    assert np.all(result.U[:, 0] <= 1 + 1e-7) and np.all(np.abs(result.U[:, 1]) <= 1 + 1e-7)
    assert_reintegration_matches(problem, result)
