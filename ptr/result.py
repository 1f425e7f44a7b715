"""What a PTR solve returns: the solution, its status and its whole history."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ptr.status import Status, SubproblemStatus


@dataclass(frozen=True)
class IterationRecord:
    """One PTR iteration, as logged.

    Attributes:
        iteration: 1-based index.
        cost: the problem's cost at the new solution (convex terms plus the
            linearized non-convex terms).
        defect: max |scaled multiple-shooting defect| of the new solution.
        vc: l1 norm of the scaled virtual control.
        vb: l1 norm of the virtual buffers.
        violation: largest scaled non-convex constraint violation at the new
            solution (0 when none is violated or there are none).
        tr: the trust-region term ``w_tr * ||z_hat - z_hat_ref||^2``.
        step: infinity norm of the scaled step.
        w_tr: the trust-region weight this iteration's subproblem used.
        subproblem: the subproblem's status.
        t_discretize, t_update, t_solve, t_solver, t_other: seconds spent
            linearizing, setting the subproblem's parameters, in the whole
            CVXPY solve call, inside the backend alone (part of ``t_solve``;
            the rest of it is CVXPY applying the parameters to the compiled
            problem data and unpacking the solution), and everything else in
            the iteration.
    """

    iteration: int
    cost: float
    defect: float
    vc: float
    vb: float
    violation: float
    tr: float
    step: float
    w_tr: float
    subproblem: SubproblemStatus
    t_discretize: float
    t_solve: float
    t_solver: float
    t_other: float
    t_update: float = 0.0

    @property
    def t_total(self) -> float:
        return self.t_discretize + self.t_update + self.t_solve + self.t_other


@dataclass(frozen=True)
class Result:
    """The outcome of :meth:`ptr.solver.Solver.solve`.

    Attributes:
        status, message: why it stopped, and what to do about it.
        X ``[N+1, nx]``, U ``[N+1, nu]``, s ``[N]``, p ``[np]``: the last
            accepted solution in physical units (the initial guess if the very
            first subproblem failed).
        extra: the plugin's extra convex variables at the solution.
        t ``[N+1]``: node times (``time_offset + cumsum(s)``).
        cost: the cost at the solution (see :class:`IterationRecord`).
        iterations: PTR iterations run.
        history: one record per iteration.
        timings: seconds: ``discretize``, ``update`` (subproblem parameters),
            ``solve`` (CVXPY call), ``solver`` (backend alone, part of
            ``solve``), ``overhead`` (the rest of the loop) and ``total``.
        defect: max scaled dynamics defect of the returned solution.
        violation: max scaled non-convex constraint violation of it.
    """

    status: Status
    message: str
    X: np.ndarray
    U: np.ndarray
    s: np.ndarray
    p: np.ndarray
    extra: dict[str, np.ndarray]
    t: np.ndarray
    cost: float
    iterations: int
    history: tuple[IterationRecord, ...]
    timings: dict[str, float]
    defect: float
    violation: float
    problem_name: str = ""
    constants: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def tf(self) -> float:
        """Total duration ``sum(s)``."""
        return float(np.sum(self.s))

    def trace(self, name: str) -> np.ndarray:
        """One history column over iterations, e.g. ``result.trace("defect")``."""
        return np.array([getattr(rec, name) for rec in self.history], dtype=float)
