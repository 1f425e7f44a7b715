"""Sparse linearization columns (``ptr.structure``): fewer CVXPY parameter
entries, the same answers, every column a linearization uses found from its
program (a ``jnp.where`` branch no sample takes included), and a clear stop
if the run-time assertion ever finds a left-out column non-zero."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import jax.numpy as jnp
import numpy as np
import pytest

import ptr
import ptr.solver as solver_module
from problems import unicycle_obstacles, zoo
from ptr.sparsity import Pattern
from ptr.structure import Columns, Structure, node_labels


def _entries(solver: ptr.Solver) -> int:
    return solver.subproblem.parameter_entries


def test_a_left_out_column_that_is_not_zero_is_named() -> None:
    cols = Columns("f", np.array([0, 1]), 4, ("x[0]", "x[1]", "u[0]", "s"))
    assert cols.dropped_nonzero(np.array([[1.0, 1.0, 0.0, 0.0]])) is None
    assert cols.dropped_nonzero(np.array([[1.0, 1.0, 0.0, 3.0]])) == "s"


def test_sparse_and_dense_columns_give_the_same_solution() -> None:
    problem = unicycle_obstacles.make()
    settings = ptr.Settings(max_iterations=200, verbose=False)
    sparse = ptr.Solver(problem, settings)
    dense = ptr.Solver(problem, dataclasses.replace(settings, sparse_jacobians=False))
    # The keep-outs read the position only: 2 of the 5 node columns (x, u).
    keep_out = sparse.structure.columns("keep-out", "constraints", 0, node_labels(problem))
    assert [keep_out.labels[i] for i in keep_out.active] == ["x[0]", "x[1]"]
    assert [G.shape for G, *_ in sparse.subproblem.con_groups] == [(41, 2), (41, 2)]
    assert [G.shape for G, *_ in dense.subproblem.con_groups] == [(41, 5), (41, 5)]
    assert _entries(sparse) == _entries(dense) - 2 * 41 * 3
    a, b = sparse.solve(), dense.solve()
    assert a.converged and b.converged
    assert a.iterations == b.iterations
    np.testing.assert_allclose(a.X, b.X, atol=1e-7)
    assert a.tf == pytest.approx(b.tf, rel=1e-9)


def _with_hidden(base: ptr.Problem) -> ptr.Problem:
    def hidden(x, u, p, c):
        return jnp.where(jnp.abs(x[2]) > 50.0, jnp.sin(x[2]), 0.0) - 1.0

    return dataclasses.replace(
        base, nonconvex_constraints=(*base.nonconvex_constraints, ptr.NonconvexConstraint(name="hidden", fn=hidden)))


def test_a_dependence_no_sample_would_see_is_in_the_columns() -> None:
    """A constraint that reads the heading only far outside the box of the
    guess (``|theta| > 50``; random points of the box never reach it, and the
    sampled columns used to miss it): its program reads ``x[2]``, so the
    column is there, and from such a reference the solve converges (it
    stopped at once when the columns were sampled)."""
    problem = _with_hidden(unicycle_obstacles.make())
    settings = ptr.Settings(max_iterations=200, verbose=False)
    solver = ptr.Solver(problem, settings)
    hidden = solver.structure.columns("hidden", "constraints", 2, node_labels(problem))
    assert [hidden.labels[i] for i in hidden.active] == ["x[2]"]
    assert solver.structure.curvature_columns("constraints", 2).tolist() == [2]
    guess = problem.guess({})
    far = ptr.Guess(X=guess.X + np.array([0.0, 0.0, 60.0]), U=guess.U, s=guess.s, p=guess.p)
    result = solver.solve(guess=far)  # it used to stop at once with SUBPROBLEM_FAILED
    assert result.converged
    # There, the linearization does use the column the samples missed.
    assert np.any(solver.model(far).constraints[2].coeff[:, 2] != 0.0)


def test_the_run_time_assertion_still_stops_a_solve_with_the_names(monkeypatch: pytest.MonkeyPatch) -> None:
    """Should the analysis ever miss a column (here: made to), the solve
    stops with SUBPROBLEM_FAILED naming the function and the variable."""
    problem = _with_hidden(unicycle_obstacles.make())
    real = solver_module.problem_structure

    def missing_heading(pb: ptr.Problem, substeps: int) -> Structure:
        st = real(pb, substeps)
        pat = st.constraints[2]
        jac = pat.jacobian.copy()
        jac[:, 2] = False
        return dataclasses.replace(st, constraints=(*st.constraints[:2], pat._replace(jacobian=jac)))

    monkeypatch.setattr(solver_module, "problem_structure", missing_heading)
    solver = ptr.Solver(problem, ptr.Settings(max_iterations=200, verbose=False))
    guess = problem.guess({})
    far = ptr.Guess(X=guess.X + np.array([0.0, 0.0, 60.0]), U=guess.U, s=guess.s, p=guess.p)
    result = solver.solve(guess=far)
    assert result.status is ptr.Status.SUBPROBLEM_FAILED
    assert "'hidden'" in result.message and "x[2]" in result.message and "sparse_jacobians=False" in result.message


# -- the structure of the repository's problems against their Jacobians -----------------------------------------
def _blocks(problem: ptr.Problem, st: Structure, models: list) -> Iterator[tuple[str, Pattern | None, list]]:
    yield "dynamics", st.dynamics, [m.dyn_coeff for m in models]
    for i, con in enumerate(problem.nonconvex_constraints):
        yield f"{con.name} (nodes)", st.constraints[i], [m.constraints[i].coeff for m in models]
        yield f"{con.name} (between)", st.interval_constraints[i], [m.interval_constraints[i].coeff for m in models]
    for j, cost in enumerate(problem.nonconvex_costs):
        yield f"cost {cost.name}", st.costs[j], [m.costs[j].coeff for m in models]


def _models(solver: ptr.Solver, count: int = 3) -> list:
    """The model at the guess and at ``count`` random points of the scaled box
    (every variable at ``center +- scale``), float constants perturbed: what
    the columns were once sampled from."""
    pb = solver.problem
    constants = pb.constant_values()
    rng = np.random.default_rng(20261212)
    models = [solver.model(solver_module.check_guess(pb, pb.guess(constants)), constants)]
    shapes = ((pb.N + 1, pb.nx), (pb.N + 1, pb.nu), (pb.N,), (pb.n_params,))
    for _ in range(count):
        point = ptr.Guess(*solver.scaling.from_scaled(*(rng.uniform(-1.0, 1.0, s) for s in shapes)))
        if pb.time_mode is ptr.TimeMode.FIXED:
            point = point._replace(s=np.full(pb.N, pb.final_time / pb.N))
        perturbed = {k: (v + rng.normal(0.0, 1.0, np.shape(v)) * np.maximum(1.0, np.abs(v))
                         if np.issubdtype(np.asarray(v).dtype, np.floating) else v) for k, v in constants.items()}
        models.append(solver.model(point, perturbed))
    return models


def _check_problem(solver: ptr.Solver) -> None:
    """At every sampled point, each block's coefficients are zero outside its
    structural columns and change (between points) only in its curvature
    columns."""
    for name, pat, coeffs in _blocks(solver.problem, solver.structure, _models(solver)):
        width = coeffs[0].shape[1]
        used = np.zeros(width, bool) if pat is None else pat.jacobian.any(axis=0)
        curved = np.zeros(width, bool) if pat is None else pat.curvature.any(axis=0)
        for c in coeffs:
            assert not np.any(c[:, ~used] != 0.0), f"{name}: a coefficient outside its columns"
        if coeffs[0].size:
            stack = np.stack(coeffs)
            varies = np.any(stack != stack[:1], axis=(0, 1))
            assert not np.any(varies & ~curved), f"{name}: a coefficient varies outside its curvature columns"


FAST_ZOO = ("double_integrator_+2_-1", "brachistochrone_free_end", "zermelo_shear_vector", "goddard")


@pytest.mark.parametrize("name", FAST_ZOO)
def test_zoo_structure_holds_the_jacobians(name: str) -> None:
    _check_problem(ptr.Solver(zoo.by_name(name).problem(), ptr.Settings(verbose=False)))


@pytest.mark.slow
@pytest.mark.parametrize("name", [c.name for c in zoo.CASES if c.name not in FAST_ZOO])
def test_zoo_structure_holds_the_jacobians_everywhere(name: str) -> None:
    _check_problem(ptr.Solver(zoo.by_name(name).problem(), ptr.Settings(verbose=False)))


@pytest.mark.slow
def test_ugv_structure_holds_the_jacobians() -> None:
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import load_scenario
    from problems.monitoring.uav import CASE_STUDY
    from problems.monitoring.ugv import UGV_SETTINGS, ugv_problem, window_layout

    scenario = load_scenario(CASE_STUDY)
    law = recovery_law(scenario.uav)
    solver = ptr.Solver(ugv_problem(scenario, law, window_layout(scenario, law)), UGV_SETTINGS)
    assert not solver.structure.dense_primitives
    _check_problem(solver)
