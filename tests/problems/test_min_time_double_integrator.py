"""The min time double integrator plugin against its known answer, re-integrated by SciPy."""

from __future__ import annotations

import numpy as np
import pytest

import ptr
from problems import min_time_double_integrator
from tests.conftest import assert_reintegration_matches, solve_registered


@pytest.mark.parametrize(
    ("x0", "v0", "mode"),
    [
        (1.0, 0.0, ptr.TimeMode.FREE_SHARED),
        (1.0, 1.0, ptr.TimeMode.FREE_SHARED),
        (1.0, 0.0, ptr.TimeMode.FREE_PER_INTERVAL),
        (1.0, 1.0, ptr.TimeMode.FREE_PER_INTERVAL),
    ],
)
def test_min_time_double_integrator(x0: float, v0: float, mode: ptr.TimeMode) -> None:
    problem, result = solve_registered("min_time_double_integrator", x0=x0, v0=v0, time_mode=mode)
    assert result.converged, result.message
    expected = min_time_double_integrator.optimal_time(x0, v0)
    assert result.tf == pytest.approx(expected, rel=0.01)
    assert result.tf >= expected * (1 - 1e-6)  # no discrete solution beats the continuous optimum
    assert np.all(np.abs(result.U) <= 1 + 1e-7)
    np.testing.assert_allclose(result.X[-1], 0.0, atol=1e-8)
    assert_reintegration_matches(problem, result)


def test_known_optimal_times() -> None:
    assert min_time_double_integrator.optimal_time(1, 0) == pytest.approx(2.0)
    assert min_time_double_integrator.optimal_time(1, 1) == pytest.approx(3.449490, abs=1e-6)
    assert min_time_double_integrator.optimal_time(-1, 0) == pytest.approx(2.0)
