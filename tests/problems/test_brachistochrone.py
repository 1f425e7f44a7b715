"""The brachistochrone plugin against its known answer, re-integrated by SciPy."""

from __future__ import annotations

import numpy as np
import pytest

from problems import brachistochrone
from tests.conftest import assert_reintegration_matches, solve_registered


def test_cycloid_time() -> None:
    assert brachistochrone.optimal_time(10, 5) == pytest.approx(1.801603, abs=1e-6)


def test_brachistochrone() -> None:
    problem, result = solve_registered("brachistochrone")
    assert result.converged, result.message
    assert result.tf == pytest.approx(1.801603, rel=0.01)
    np.testing.assert_allclose(result.X[-1, :2], [10.0, 5.0], atol=1e-8)
    # Energy is conserved along the slide: v^2 = 2 g (y0 - y).
    np.testing.assert_allclose(result.X[:, 2] ** 2, 2 * brachistochrone.G * (10.0 - result.X[:, 1]), atol=1e-5)
    assert_reintegration_matches(problem, result)
