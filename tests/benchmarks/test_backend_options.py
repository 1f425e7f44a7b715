"""benchmarks/backend_options.py's machinery, on a small problem."""

from __future__ import annotations

import clarabel

import ptr
from benchmarks.backend_options import clarabel_meter
from problems import min_energy_double_integrator


def test_the_meter_counts_every_clarabel_solve_and_puts_clarabel_back() -> None:
    original = clarabel.DefaultSolver
    with clarabel_meter() as tally:
        result = ptr.solve(min_energy_double_integrator.make(), ptr.Settings(verbose=False))
    assert clarabel.DefaultSolver is original
    assert result.status is ptr.Status.CONVERGED
    # One Clarabel solve per subproblem solve (the step, and a correction when tried).
    assert tally["solves"] >= result.iterations and tally["iterations"] >= tally["solves"]
    assert tally["cpu_s"] > 0
