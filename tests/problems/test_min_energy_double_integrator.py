"""The min energy double integrator plugin against its known answer, re-integrated by SciPy."""

from __future__ import annotations

import numpy as np
import pytest

from problems import min_energy_double_integrator
from tests.conftest import assert_reintegration_matches, solve_registered


@pytest.mark.parametrize(("d", "T"), [(1.0, 1.0), (3.0, 2.0)])
def test_min_energy_double_integrator(d: float, T: float) -> None:
    problem, result = solve_registered("min_energy_double_integrator", d=d, T=T)
    assert result.converged, result.message
    expected = min_energy_double_integrator.optimal_cost(d, T)
    assert result.cost == pytest.approx(expected, rel=1e-6)  # FOH represents the linear optimum exactly
    t = result.t
    np.testing.assert_allclose(result.U[:, 0], 6 * d / T**2 - 12 * d * t / T**3, atol=1e-4 * 6 * d / T**2)
    assert_reintegration_matches(problem, result)
