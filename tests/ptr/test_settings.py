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


def test_backend_options_are_ptrs_defaults_under_the_users() -> None:
    """Clarabel gets ptr's defaults (no iterative refinement), each of which
    ``solver_options`` can override; another backend gets none of them."""
    from ptr.settings import BACKEND_DEFAULTS

    assert ptr.Settings().backend_options() == {"iterative_refinement_enable": False}
    mine = ptr.Settings(solver_options={"iterative_refinement_enable": True, "max_iter": 50})
    assert mine.backend_options() == {"iterative_refinement_enable": True, "max_iter": 50}
    assert ptr.Settings(solver=ptr.ConvexSolver.OSQP, solver_options={"eps_abs": 1e-9}).backend_options() == {
        "eps_abs": 1e-9}
    assert ptr.ConvexSolver.OSQP not in BACKEND_DEFAULTS


def test_clarabel_is_built_with_the_backend_options(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each Clarabel solve gets the merged options, and the subproblems'
    answers do not depend on the refinement beyond Clarabel's tolerance."""
    import clarabel

    from problems import min_energy_double_integrator

    seen, original = [], clarabel.DefaultSolver

    def recording(*args):
        seen.append(args[-1].iterative_refinement_enable)
        return original(*args)

    monkeypatch.setattr(clarabel, "DefaultSolver", recording)
    default = ptr.solve(min_energy_double_integrator.make(), ptr.Settings(verbose=False))
    n_default = len(seen)
    refined = ptr.solve(min_energy_double_integrator.make(),
                        ptr.Settings(verbose=False, solver_options={"iterative_refinement_enable": True}))
    assert n_default > 0 and seen[:n_default] == [False] * n_default
    assert len(seen) > n_default and all(seen[n_default:])
    assert default.status is refined.status is ptr.Status.CONVERGED
    np.testing.assert_allclose(default.cost, refined.cost, rtol=1e-9)
