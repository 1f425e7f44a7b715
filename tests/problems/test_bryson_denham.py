"""The bryson denham plugin against its known answer, re-integrated by SciPy."""

from __future__ import annotations

import numpy as np
import pytest

from problems import bryson_denham
from tests.conftest import assert_reintegration_matches, solve_registered


def test_bryson_denham() -> None:
    problem, result = solve_registered("bryson_denham")
    assert result.converged, result.message
    l = 1.0 / 9.0
    assert result.cost == pytest.approx(bryson_denham.optimal_cost(l), rel=0.01)
    assert np.max(result.X[:, 0]) <= l + 1e-7
    # The constraint is active on the arc [3 l, 1 - 3 l].
    arc = (result.t > 3 * l + 1e-9) & (result.t < 1 - 3 * l - 1e-9)
    np.testing.assert_allclose(result.X[arc, 0], l, atol=1e-5)
    assert_reintegration_matches(problem, result)
