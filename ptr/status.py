"""Outcome of a PTR solve: an enum whose values carry the actionable message."""

from __future__ import annotations

import enum


class Status(enum.Enum):
    """Why the PTR loop stopped. ``status.message`` says what to do about it."""

    CONVERGED = (
        "converged",
        "the predicted decrease of the merit function, the dynamics defect, the non-convex violation and the "
        "virtual control and buffers are all below their tolerances",
    )
    MAX_ITERATIONS = (
        "max_iterations",
        "not converged within max_iterations: raise it, or improve the initial guess",
    )
    SUBPROBLEM_INFEASIBLE = (
        "subproblem_infeasible",
        "a convex subproblem was infeasible: the convex constraints or bounds contradict each other",
    )
    SUBPROBLEM_UNBOUNDED = (
        "subproblem_unbounded",
        "a convex subproblem was unbounded: bound the variables or raise the trust-region weight w_tr",
    )
    STALLED = (
        "stalled",
        "the trust region reached w_tr_max and its step was still refused: no step the linearization can "
        "predict improves the merit function (a point that is not feasible may be a local minimum of the "
        "infeasibility: the problem may be infeasible); try a better guess",
    )
    NONFINITE = (
        "nonfinite",
        "the dynamics, a constraint or a cost evaluated to a non-finite number at the last step, and at every "
        "shorter step tried: check the function named in the message for a division by zero, a log or sqrt of "
        "a negative number, or an overflow",
    )
    SUBPROBLEM_FAILED = (
        "subproblem_failed",
        "the convex solver failed (numerical trouble): check the scaling, or try another backend",
    )

    def __init__(self, label: str, message: str) -> None:
        self.label = label
        self.message = message

    @property
    def ok(self) -> bool:
        """True only for :attr:`CONVERGED`."""
        return self is Status.CONVERGED


class SubproblemStatus(enum.Enum):
    """The status of one convex subproblem, mapped explicitly from CVXPY's."""

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    FAILED = "failed"

    @property
    def usable(self) -> bool:
        """A solution exists (possibly inaccurate) and the loop may go on."""
        return self in (SubproblemStatus.OPTIMAL, SubproblemStatus.OPTIMAL_INACCURATE)


def map_cvxpy_status(status: str | None) -> SubproblemStatus:
    """Map a CVXPY status string to :class:`SubproblemStatus` (explicitly)."""
    import cvxpy as cp

    table = {
        cp.OPTIMAL: SubproblemStatus.OPTIMAL,
        cp.OPTIMAL_INACCURATE: SubproblemStatus.OPTIMAL_INACCURATE,
        cp.INFEASIBLE: SubproblemStatus.INFEASIBLE,
        cp.INFEASIBLE_INACCURATE: SubproblemStatus.INFEASIBLE,
        cp.UNBOUNDED: SubproblemStatus.UNBOUNDED,
        cp.UNBOUNDED_INACCURATE: SubproblemStatus.UNBOUNDED,
        cp.USER_LIMIT: SubproblemStatus.FAILED,
        cp.SOLVER_ERROR: SubproblemStatus.FAILED,
    }
    return table.get(status, SubproblemStatus.FAILED)


def loop_status(sub: SubproblemStatus) -> Status:
    """The PTR status to end with when a subproblem is not usable."""
    return {
        SubproblemStatus.INFEASIBLE: Status.SUBPROBLEM_INFEASIBLE,
        SubproblemStatus.UNBOUNDED: Status.SUBPROBLEM_UNBOUNDED,
    }.get(sub, Status.SUBPROBLEM_FAILED)
