"""Sparse linearization columns (``ptr.structure``): fewer CVXPY parameter
entries, the same answers, and a clear stop when a left-out column turns
non-zero."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import ptr
from problems import unicycle_obstacles
from ptr.structure import Columns, used_columns


def _entries(solver: ptr.Solver) -> int:
    return solver.subproblem.parameter_entries


def test_used_columns_counts_nonzero_and_non_finite() -> None:
    a = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, np.nan]])
    b = np.array([[2.0, 0.0, 0.0, 0.0]])
    assert used_columns([a, b], 4).tolist() == [0, 1, 3]
    cols = Columns("f", np.array([0, 1]), 4, ("x[0]", "x[1]", "u[0]", "s"))
    assert cols.dropped_nonzero(np.array([[1.0, 1.0, 0.0, 0.0]])) is None
    assert cols.dropped_nonzero(np.array([[1.0, 1.0, 0.0, 3.0]])) == "s"


def test_sparse_and_dense_columns_give_the_same_solution() -> None:
    problem = unicycle_obstacles.make()
    settings = ptr.Settings(max_iterations=200, verbose=False)
    sparse = ptr.Solver(problem, settings)
    dense = ptr.Solver(problem, dataclasses.replace(settings, sparse_jacobians=False))
    # The keep-outs read the position only: 2 of the 5 node columns (x, u).
    keep_out = sparse.subproblem.con_groups[0][-1]
    assert [keep_out.labels[i] for i in keep_out.active] == ["x[0]", "x[1]"]
    assert [G.shape for G, *_ in sparse.subproblem.con_groups] == [(41, 2), (41, 2)]
    assert [G.shape for G, *_ in dense.subproblem.con_groups] == [(41, 5), (41, 5)]
    assert _entries(sparse) == _entries(dense) - 2 * 41 * 3
    a, b = sparse.solve(), dense.solve()
    assert a.converged and b.converged
    assert a.iterations == b.iterations
    np.testing.assert_allclose(a.X, b.X, atol=1e-7)
    assert a.tf == pytest.approx(b.tf, rel=1e-9)


def test_a_dependence_the_samples_missed_stops_the_solve_with_its_name() -> None:
    """A constraint that reads the heading only far outside the sampled box
    (``|theta| > 50``): the sampled columns miss it; at such a reference the
    solve stops with SUBPROBLEM_FAILED and a message naming the constraint
    and the variable, and the dense layout solves it."""
    base = unicycle_obstacles.make()

    def hidden(x, u, p, c):
        return jnp.where(jnp.abs(x[2]) > 50.0, jnp.sin(x[2]), 0.0) - 1.0

    problem = dataclasses.replace(
        base,
        nonconvex_constraints=(*base.nonconvex_constraints, ptr.NonconvexConstraint(name="hidden", fn=hidden)),
    )
    settings = ptr.Settings(max_iterations=200, verbose=False)
    solver = ptr.Solver(problem, settings)
    guess = problem.guess({})
    far = ptr.Guess(X=guess.X + np.array([0.0, 0.0, 60.0]), U=guess.U, s=guess.s, p=guess.p)
    result = solver.solve(guess=far)
    assert result.status is ptr.Status.SUBPROBLEM_FAILED
    assert "'hidden'" in result.message and "x[2]" in result.message and "sparse_jacobians=False" in result.message
    dense = ptr.Solver(problem, dataclasses.replace(settings, sparse_jacobians=False)).solve(guess=far)
    assert dense.status is not ptr.Status.SUBPROBLEM_FAILED
