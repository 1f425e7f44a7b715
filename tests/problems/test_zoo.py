"""The problem zoo (project issue 13): every zoo problem, solved from the default settings,
must converge to its certified optimum, and its answer must survive an independent
re-integration and constraint check.

This is the acceptance test of issue 13: nothing is tuned per case. A failure
here says which problem today's core cannot solve from its defaults, and how
(the message gives the status, the iterations and the error).

The cases in :data:`KNOWN_FAILURES` are today's core's known failures, each
with how it fails (measured with ``python -m benchmarks.zoo``; issue 13 stays
open on them). They are strict expected failures: the day one of them passes,
this test fails and asks for the entry to be removed.
"""

from __future__ import annotations

import numpy as np
import pytest

import ptr
from benchmarks.zoo_checks import constraint_violations, recomputed_cost
from problems.zoo import CASES
from tests.conftest import assert_reintegration_matches

TOLERANCE = 5e-3  # relative to the certified optimum (issue 13)
FEASIBILITY = 1e-6  # relative to each bound's size


#: Zoo cases the shipped core does not solve from ``ptr.Settings()``, and how.
KNOWN_FAILURES: dict[str, str] = {
    "double_integrator_+0.5_+2": (
        "the first step collapses t_f to its lower bound with the virtual control absorbing the defect; "
        "STALLED there (an infeasible stationary point of the l1 merit: u = -1 on every interval, t_f 0.99, "
        "and PTR re-started from it stalls again with the curvature on or off); converges with "
        "curvature=False from the guess, and with TrustRegion(final_time=3)"),
    "parallel_parking": (
        "the guess is at rest (v = 0), where the linearization cannot move the car sideways; "
        "STALLED with the lateral defect in the virtual control"),
    "orbit_raising": (
        "CONVERGED to a feasible point of r(t_f) = 1.385 against the certified 1.5245 (a local optimum "
        "or an early stop; with curvature off and the identity trust metric it reaches 1.5235)"),
}


def _marked(case):
    if case.name in KNOWN_FAILURES:
        return pytest.param(case, id=case.name,
                            marks=pytest.mark.xfail(reason=KNOWN_FAILURES[case.name], strict=True))
    return pytest.param(case, id=case.name)


@pytest.mark.parametrize("case", [_marked(c) for c in CASES])
def test_zoo_case_converges_to_its_certified_optimum(case) -> None:
    problem = case.problem()
    result = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    cost = recomputed_cost(problem, result)
    error = case.relative_error(cost)
    summary = (f"{case.name}: {result.status.label} after {result.iterations} iterations, cost {cost:.9g}, "
               f"certified {case.optimum:.9g}, relative error {error:.2e}")
    if not result.converged:
        pytest.fail(summary)
    if error > TOLERANCE:
        pytest.fail(summary)
    assert_reintegration_matches(problem, result)
    worst = constraint_violations(problem, result)
    if case.violations is not None:
        worst.update(case.violations(result, **case.kwargs))
    bad = {k: v for k, v in worst.items() if v > FEASIBILITY}
    if bad:
        pytest.fail(f"{summary}; violated: {bad}")


def test_known_failures_name_zoo_cases() -> None:
    """Every known failure is a zoo case (a renamed case cannot hide in the list)."""
    assert set(KNOWN_FAILURES) <= {c.name for c in CASES}


def test_every_case_is_certified() -> None:
    """Every case has a finite certified optimum and says how it was certified."""
    assert len(CASES) >= 22
    assert len({c.name for c in CASES}) == len(CASES)
    for case in CASES:
        assert np.isfinite(case.optimum), case.name
        assert case.continuous is None or np.isfinite(case.continuous), case.name
        assert case.certificate, case.name


def test_every_family_is_registered_by_entry_point() -> None:
    from importlib.metadata import entry_points

    names = {ep.name for ep in entry_points(group="ptr.problems")}
    assert {c.family for c in CASES} <= names
