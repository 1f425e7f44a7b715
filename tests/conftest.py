"""Shared test helpers. Importing ``ptr`` enables JAX's 64-bit mode."""

from __future__ import annotations

import numpy as np
import pytest

import ptr
from ptr.propagate import propagate
from ptr.registry import recommended_settings


def solve_registered(name: str, **kwargs: object) -> tuple[ptr.Problem, ptr.Result]:
    """Solve registered problem ``name`` (factory kwargs) with its recommended settings."""
    problem = ptr.get(name)(**kwargs)
    settings = ptr.Settings(**{**recommended_settings(name), "verbose": False})
    return problem, ptr.Solver(problem, settings).solve()


def assert_reintegration_matches(problem: ptr.Problem, result: ptr.Result, rel: float = 1e-6) -> None:
    """Single-shooting SciPy re-integration of the returned inputs hits every node,
    within ``rel`` of each state's range over the trajectory."""
    prop = propagate(problem.dynamics, result.t, result.X, result.U, result.p, result.constants)
    span = np.maximum(np.ptp(result.X, axis=0), 1e-3)
    worst = float(np.max(np.abs(prop.error) / span))
    assert worst <= rel, f"re-integrated nodes differ by {worst:.3e} of the state range (> {rel})"


@pytest.fixture
def registered():
    return solve_registered
