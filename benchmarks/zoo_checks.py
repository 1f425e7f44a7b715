"""Checks of a zoo solution that do not trust the solver: the cost re-evaluated from the
returned trajectory, and every constraint of the declaration evaluated on it."""

from __future__ import annotations

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr
from ptr.problem import Variables


def _variables(problem: ptr.Problem, result: ptr.Result) -> Variables:
    """The returned trajectory in the shape a plugin's convex cost and constraints expect (numbers, not
    variables: CVXPY then evaluates them)."""
    s = np.asarray(result.s, float)
    return Variables(X=np.asarray(result.X, float), U=np.asarray(result.U, float), s=s,
                     p=np.asarray(result.p, float), tf=float(np.sum(s)), c=dict(result.constants),
                     extra=dict(result.extra), ref=None)


def recomputed_cost(problem: ptr.Problem, result: ptr.Result) -> float:
    """The plugin's convex cost evaluated on the returned trajectory."""
    value = problem.convex_cost(_variables(problem, result))
    return float(value.value) if isinstance(value, cp.Expression) else float(value)


def constraint_violations(problem: ptr.Problem, result: ptr.Result) -> dict[str, float]:
    """The largest violation of each declared constraint on the returned trajectory, relative to the size
    of the bound (or 1): the boxes on ``x``, ``u`` and ``s``, the boundary values, the convex constraints
    (evaluated by CVXPY on the numbers) and the non-convex ones at their nodes (their own functions, over
    their declared scale). 0 or less: satisfied."""
    X, U, s = (np.asarray(a, float) for a in (result.X, result.U, result.s))
    out: dict[str, float] = {}

    def box(label, A, bounds):
        if bounds is None:
            return
        lo = np.broadcast_to(np.asarray(bounds[0], float), A.shape)
        hi = np.broadcast_to(np.asarray(bounds[1], float), A.shape)
        size = np.maximum(1.0, np.maximum(np.where(np.isfinite(lo), abs(lo), 0), np.where(np.isfinite(hi), abs(hi), 0)))
        below = np.where(np.isfinite(lo), (lo - A) / size, -np.inf)
        above = np.where(np.isfinite(hi), (A - hi) / size, -np.inf)
        out[label] = float(max(np.max(below), np.max(above)))

    box("x_bounds", X, problem.x_bounds)
    box("u_bounds", U, problem.u_bounds)
    if problem.time_mode is not ptr.TimeMode.FIXED:
        box("s_bounds", s, problem.s_bounds)
    else:
        out["final_time"] = abs(float(np.sum(s)) - problem.final_time) / problem.final_time
    for label, node, state in (("initial_state", 0, problem.initial_state), ("final_state", -1, problem.final_state)):
        if state is None:
            continue
        state = np.asarray(state, float)
        m = np.isfinite(state)
        out[label] = float(np.max(np.abs(X[node, m] - state[m]) / np.maximum(1.0, np.abs(state[m])), initial=0.0))
    if problem.convex_constraints is not None:
        for i, con in enumerate(problem.convex_constraints(_variables(problem, result))):
            size = max(1.0, float(np.max(np.abs(np.asarray(con.args[1].value, float)))))
            out[f"convex_{i}"] = float(np.max(np.asarray(con.violation(), float))) / size
    for con in problem.nonconvex_constraints:
        c = {k: jnp.asarray(v) for k, v in result.constants.items()}
        vals = [np.atleast_1d(np.asarray(con.fn(jnp.asarray(X[k]), jnp.asarray(U[k]), jnp.asarray(result.p), c)))
                for k in problem.node_indices(con)]
        v = np.concatenate(vals) / con.scale
        out[con.name] = float(np.max(np.abs(v)) if con.kind is ptr.ConstraintKind.EQUALITY else np.max(v))
    return out
