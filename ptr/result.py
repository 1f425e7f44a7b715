"""What a PTR solve returns: the solution, its status and its whole history."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ptr.status import Status, SubproblemStatus


@dataclass(frozen=True)
class IterationRecord:
    """One PTR iteration, as logged: one subproblem step, accepted or not.

    Attributes:
        iteration: 1-based index.
        accepted: whether the step became the new reference.
        cost: the true cost ``J`` at the step's point (convex terms plus the
            non-convex costs evaluated there), in the problem's units.
        merit: the merit function there (normalized cost plus ``mu`` times
            the l1 infeasibility, :mod:`ptr.merit`).
        predicted, actual: the decrease of the merit function the subproblem
            predicted, and the one the nonlinear functions showed.
        rho: ``actual / predicted``, the quantity the trust-region rule
            decides on (:class:`ptr.settings.TrustRegion`).
        mu: the penalty of the merit function (from the multipliers).
        defect: max |scaled multiple-shooting defect| at the step's point.
        violation: largest scaled non-convex constraint violation there.
        vc, vb: the largest scaled virtual control and virtual buffer.
        step: infinity norm of the scaled step.
        w_tr: the trust-region weight this iteration's subproblem used.
        corrected: the step is the second-order correction of the
            subproblem's first answer.
        nonmonotone: the ratio test refused the step and the non-monotone
            test accepted it (:class:`ptr.settings.TrustRegion`).
        subproblem: the (last) subproblem's status.
        t_discretize, t_update, t_solve, t_solver, t_other: seconds spent
            linearizing (and the curvature), setting the subproblem's values,
            in the whole convex solve call (both solves when corrected),
            inside the backend alone (part of ``t_solve``), and everything
            else in the iteration.
    """

    iteration: int
    accepted: bool
    cost: float
    merit: float
    predicted: float
    actual: float
    rho: float
    mu: float
    defect: float
    violation: float
    vc: float
    vb: float
    step: float
    w_tr: float
    corrected: bool
    subproblem: SubproblemStatus
    t_discretize: float
    t_update: float
    t_solve: float
    t_solver: float
    t_other: float
    nonmonotone: bool = False

    @property
    def t_total(self) -> float:
        return self.t_discretize + self.t_update + self.t_solve + self.t_other


@dataclass(frozen=True)
class Result:
    """The outcome of :meth:`ptr.solver.Solver.solve`.

    Attributes:
        status, message: why it stopped, and what to do about it.
        X ``[N+1, nx]``, U ``[N+1, nu]``, s ``[N]``, p ``[np]``: the last
            accepted reference in physical units (the initial guess if no
            step was accepted).
        extra: the plugin's extra convex variables at that solution (empty
            if no step was accepted).
        t ``[N+1]``: node times (``time_offset + cumsum(s)``).
        cost: the true cost at the solution, in the problem's units.
        cost_scale: what the cost was divided by inside the solve (its
            magnitude at the initial guess, or 1), so that penalty and trust
            weights mean the same on every problem.
        iterations: PTR iterations run (rejected steps included).
        accepted: how many of them were accepted.
        history: one :class:`IterationRecord` per iteration.
        timings: seconds: ``discretize``, ``update`` (subproblem values),
            ``solve`` (convex solves), ``solver`` (backend alone, part of
            ``solve``), ``overhead`` (the rest of the loop) and ``total``.
        defect: max scaled dynamics defect of the returned solution.
        violation: max scaled non-convex constraint violation of it.
        problem_name: the problem's name.
        constants: the runtime constants it was solved with.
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
    cost_scale: float = 1.0
    accepted: int = 0
    problem_name: str = ""
    constants: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def tf(self) -> float:
        """Total duration ``sum(s)``."""
        return float(np.sum(self.s))

    def trace(self, name: str, *, accepted_only: bool = False) -> np.ndarray:
        """One history column over iterations, e.g. ``result.trace("defect")``
        (only the accepted steps with ``accepted_only``)."""
        return np.array([getattr(rec, name) for rec in self.history if rec.accepted or not accepted_only],
                        dtype=float)
