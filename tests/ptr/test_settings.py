"""Settings and Problem validation: one clear message naming the field and value."""

from __future__ import annotations

import numpy as np
import pytest

import ptr


@pytest.mark.parametrize(
    ("field", "value", "pattern"),
    [
        ("max_iterations", 0, r"Settings.max_iterations must be an int >= 1, got 0"),
        ("w_vc", -1.0, r"Settings.w_vc must be a float > 0, got -1.0"),
        ("tol_optimality", -1e-3, r"Settings.tol_optimality must be a float >= 0"),
        ("tol_virtual", float("nan"), r"Settings.tol_virtual must be a float >= 0"),
        ("trust_region", 1.0, r"Settings.trust_region must be a ptr.TrustRegion"),
        ("curvature", "yes", r"Settings.curvature must be a bool"),
        ("solver_options", [1], r"Settings.solver_options must be a mapping"),
        ("rk4_substeps", 2.5, r"Settings.rk4_substeps must be an int >= 1, got 2.5"),
        ("solver", "CLARABEL", r"Settings.solver must be a ConvexSolver"),
        ("verbose", 1, r"Settings.verbose must be a bool"),
    ],
)
def test_settings_reject_bad_values(field: str, value: object, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        ptr.Settings(**{field: value})


def test_settings_are_frozen() -> None:
    settings = ptr.Settings()
    with pytest.raises(AttributeError):
        settings.w_vc = 3.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        settings.trust_region.w_tr = 3.0  # type: ignore[misc]


def _problem(**kw: object) -> ptr.Problem:
    base = {
        "name": "p", "nx": 2, "nu": 1, "N": 5, "dynamics": lambda x, u, p, c: x,
        "guess": lambda c: None, "time_mode": ptr.TimeMode.FIXED, "final_time": 1.0,
    }
    return ptr.Problem(**{**base, **kw})


@pytest.mark.parametrize(
    ("kw", "pattern"),
    [
        ({"N": 0}, "N must be an int >= 1, got 0"),
        ({"final_time": None}, "FIXED needs final_time > 0"),
        ({"time_mode": ptr.TimeMode.FREE_SHARED}, "FREE_SHARED needs s_bounds"),
        ({"time_mode": ptr.TimeMode.FREE_SHARED, "s_bounds": (1.0, 0.5)}, "s_bounds must satisfy"),
        ({"x_bounds": (np.zeros(3), np.ones(3))}, r"x_bounds must broadcast to \[2\]"),
        ({"u_bounds": (np.ones(1), np.zeros(1))}, "u_bounds has lower > upper"),
        ({"initial_state": np.zeros(3)}, r"initial_state must have shape \(2,\)"),
        (
            {"nonconvex_constraints": (ptr.NonconvexConstraint(name="g", fn=lambda x, u, p, c: x[0], nodes=[9]),)},
            "constraint 'g' has nodes outside 0..5",
        ),
    ],
)
def test_problem_rejects_bad_definitions(kw: dict, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        _problem(**kw)
