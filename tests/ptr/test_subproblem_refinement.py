"""Clarabel's iterative refinement on demand (``Settings.refinement_on_demand``; ptr/subproblem.py, direct rows)."""

from __future__ import annotations

import numpy as np
import pytest

import ptr
from problems import unicycle_obstacles


class _Recorder:
    """Stands in for ``clarabel.DefaultSolver``: records each call's
    refinement setting and data, and reports ``AlmostSolved`` for the calls
    listed in ``inexact`` (by index), with the real solution otherwise."""

    def __init__(self, original, inexact=()):
        self.original, self.inexact, self.calls = original, set(inexact), []

    def __call__(self, P, q, A, b, cones, settings):
        index = len(self.calls)
        self.calls.append((settings.iterative_refinement_enable, np.array(b)))
        solver, inexact = self.original(P, q, A, b, cones, settings), index in self.inexact

        class Run:
            def solve(self):
                sol = solver.solve()
                if not inexact:
                    return sol

                class Inexact:
                    def __getattr__(self, name):
                        return getattr(sol, name)

                    status = "AlmostSolved"

                return Inexact()

        return Run()


def _solve(monkeypatch, inexact=(), **settings):
    import clarabel

    settings = {"refinement_on_demand": True, **settings}
    recorder = _Recorder(clarabel.DefaultSolver, inexact)
    monkeypatch.setattr(clarabel, "DefaultSolver", recorder)
    solver = ptr.Solver(unicycle_obstacles.make(), ptr.Settings(verbose=False, **settings))
    return solver, solver.solve(), recorder


def test_by_default_every_solve_is_refined(monkeypatch: pytest.MonkeyPatch) -> None:
    solver, result, recorder = _solve(monkeypatch, refinement_on_demand=False)
    assert result.status is ptr.Status.CONVERGED
    assert recorder.calls and all(refined for refined, _ in recorder.calls)
    assert solver.subproblem.refinement_stats["switched_on"] == 0


def test_the_refinement_is_off_while_every_solve_ends_solved(monkeypatch: pytest.MonkeyPatch) -> None:
    solver, result, recorder = _solve(monkeypatch)
    assert result.status is ptr.Status.CONVERGED
    assert recorder.calls and not any(refined for refined, _ in recorder.calls)
    assert solver.subproblem.refinement_stats["switched_on"] == 0


def test_an_inexact_solve_is_repeated_refined_and_the_refinement_stays_on(monkeypatch: pytest.MonkeyPatch) -> None:
    """The third Clarabel call ends ``AlmostSolved`` without refinement: it is
    solved again, on the same data, with refinement, and every later call of
    that PTR solve is refined; the next solve of the Solver starts without."""
    solver, result, recorder = _solve(monkeypatch, inexact={2})
    refined = [r for r, _ in recorder.calls]
    assert refined[:3] == [False, False, False] and all(refined[3:])
    np.testing.assert_array_equal(recorder.calls[3][1], recorder.calls[2][1])
    assert solver.subproblem.refinement_stats["switched_on"] == 1
    n = len(recorder.calls)
    again = solver.solve()
    assert not recorder.calls[n][0]
    assert again.status is result.status is ptr.Status.CONVERGED


def test_an_explicit_setting_is_kept_whatever_the_status(monkeypatch: pytest.MonkeyPatch) -> None:
    for value in (True, False):
        solver, _, recorder = _solve(monkeypatch, inexact={0}, solver_options={"iterative_refinement_enable": value})
        assert [r for r, _ in recorder.calls] == [value] * len(recorder.calls)
        assert solver.subproblem.refinement_stats["switched_on"] == 0


def test_on_demand_and_always_refined_reach_the_same_optimum() -> None:
    on_demand = ptr.solve(unicycle_obstacles.make(), ptr.Settings(verbose=False, refinement_on_demand=True))
    always = ptr.solve(unicycle_obstacles.make(), ptr.Settings(verbose=False))
    assert on_demand.status is always.status is ptr.Status.CONVERGED
    np.testing.assert_allclose(on_demand.cost, always.cost, rtol=1e-6)
