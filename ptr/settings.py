"""PTR settings: one frozen, keyword-only dataclass, validated on construction.

Every default lives here. An invalid value raises ``ValueError`` naming the
field and the value it got.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


class ConvexSolver(enum.Enum):
    """Backend for the convex subproblems (CVXPY solver names)."""

    CLARABEL = "CLARABEL"
    OSQP = "OSQP"
    SCS = "SCS"
    ECOS = "ECOS"

    def available(self) -> bool:
        """Whether CVXPY can use this backend on this machine."""
        import cvxpy as cp

        return self.value in cp.installed_solvers()


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Settings of the PTR loop.

    Attributes:
        max_iterations: PTR iterations at most.
        w_tr: weight of the soft trust region ``w_tr * ||z_hat - z_hat_ref||^2``
            on the scaled step (larger: shorter, safer steps; smaller: faster
            progress but possible oscillation); with ``adapt_w_tr`` only the
            starting value.
        w_vc: weight of the exact l1 penalty on virtual control (must exceed
            the dynamics' multipliers for the penalty to be exact).
        w_vb: weight of the exact l1 penalty on virtual buffers of linearized
            non-convex constraints.
        tol_step: converged when the scaled step's infinity norm is below it,
        tol_cost: ... or when the cost changed by less than ``tol_cost`` times
            ``max(1, |cost|)`` over the last iteration (a flat optimum, e.g. the
            free distribution of time among the intervals of a bang arc, lets
            the step creep long after the cost has settled);
        tol_vc: and in either case the l1 norm of the (scaled) virtual control below it.
        tol_vb: ... and the l1 norm of the virtual buffers below it.
        tol_defect: ... and the scaled multiple-shooting dynamics defect of the
            new solution below it.
        tol_feasibility: ... and the largest violation of a non-convex
            constraint at the new solution (in its scaled units) below it.
        adapt_w_tr: adapt the trust-region weight every iteration: multiply it
            by ``tr_factor`` when the linearization's relative error over the
            step exceeds ``tr_model_error`` or when the step reverses the
            previous one (cosine below ``-tr_cosine``: oscillation); divide it
            when the step continues the previous one (cosine above
            ``tr_crawl_cosine``) at about the same length (at least
            ``tr_crawl_ratio`` of it), with an accurate linearization (a crawl
            at the pace the trust region allows; a step that shrinks faster is
            a healthy convergence and is left alone). ``w_tr`` is then only the starting
            weight. Off: plain PTR with a fixed weight.
        w_tr_min, w_tr_max: the range the adapted weight stays in.
        tr_factor: the factor the weight changes by (> 1).
        tr_cosine: the reversal cosine threshold, in (0, 1).
        tr_crawl_cosine, tr_crawl_ratio: the crawl thresholds, in (0, 1).
        tr_model_error: the relative linearization error (the defect after a
            step that the virtual control does not account for, over the step;
            scaled) above which the weight is stiffened.
        tr_inputs_by_interval: weigh each node's input step in the trust
            region by how long it acts, ``(s_{k-1} + s_k) / (2 mean(s))`` of
            the reference (free per-interval time only): an input next to
            short intervals barely moves the trajectory and should not be held
            back like one acting over long intervals. For meshes whose interval
            lengths differ by orders of magnitude.
        tr_stall_iterations: stiffen the trust region (``w_tr * tr_factor``)
            when the cost has moved by less than ``tol_cost`` per iteration
            over this many iterations (relative, max minus min) and the
            iterate still is not converged: the cost has settled, but steps
            of the size the trust region allows keep the linearization error
            (the defect, a between-node violation) above its tolerance, or
            drift along a flat direction. Shorter steps then let the
            iterates settle. 0 turns it off.
        stuck_iterations: stop with ``Status.STALLED`` when, for this many
            iterations in a row, the trust-region weight sat at ``w_tr_max``
            or the step was below ``tol_step``, and the infeasibility (the
            largest of the defect, the virtual control and buffers, the
            violation) fell by less than a tenth over them: the iterates are
            stuck at an infeasible point, and going on only burns
            iterations. 0 turns it off.
        subproblem_retries: when the backend fails numerically on a
            subproblem, retry it from the same reference this many times in a
            row, each with the trust-region weight stiffened by ``tr_factor**2``,
            before stopping with ``SUBPROBLEM_FAILED``.
        sparse_jacobians: give subproblem parameters only to the columns of
            each linearization that can be non-zero, found by sampling when
            the Solver is built (:mod:`ptr.structure`): far fewer parameter
            entries, so CVXPY compiles faster in less memory. A left-out
            column that turns non-zero stops the solve with a message; turn
            this off then.
        direct_rows: with Clarabel, keep the rows that change every iteration
            (the discretized dynamics, eq. 23, and the linearized non-convex
            constraints) out of CVXPY and stack them straight onto its conic
            data (:mod:`ptr.assembly`): CVXPY's compile time and memory then
            no longer grow as variables x parameter entries. The problem
            solved is the same. Other backends always take the CVXPY path.
        rk4_substeps: RK4 steps per interval in the discretization (eq. 23).
        solver: convex backend.
        solver_options: passed to the backend through CVXPY.
        verbose: print the iteration table.
    """

    max_iterations: int = 100
    w_tr: float = 3e-3
    w_vc: float = 1e4
    w_vb: float = 1e4
    tol_step: float = 1e-4
    tol_cost: float = 1e-9
    tol_vc: float = 1e-7
    tol_vb: float = 1e-7
    tol_defect: float = 1e-6
    tol_feasibility: float = 1e-6
    adapt_w_tr: bool = True
    w_tr_min: float = 1e-4
    w_tr_max: float = 1e4
    tr_factor: float = 2.0
    tr_cosine: float = 0.5
    tr_crawl_cosine: float = 0.8
    tr_crawl_ratio: float = 0.8
    tr_model_error: float = 0.1
    tr_inputs_by_interval: bool = False
    tr_stall_iterations: int = 0
    stuck_iterations: int = 30
    subproblem_retries: int = 2
    sparse_jacobians: bool = True
    direct_rows: bool = True
    curvature: bool = False
    curvature_global: bool = False
    penalty_al: bool = False
    rk4_substeps: int = 10
    solver: ConvexSolver = ConvexSolver.CLARABEL
    solver_options: Mapping[str, Any] = field(default_factory=dict)
    verbose: bool = True

    def __post_init__(self) -> None:
        for name in ("max_iterations", "rk4_substeps"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"Settings.{name} must be an int >= 1, got {value!r}")
        for name in ("subproblem_retries", "tr_stall_iterations", "stuck_iterations"):
            r = getattr(self, name)
            if not isinstance(r, int) or isinstance(r, bool) or r < 0:
                raise ValueError(f"Settings.{name} must be an int >= 0, got {r!r}")
        for name in ("w_tr", "w_vc", "w_vb", "w_tr_min", "w_tr_max"):
            value = getattr(self, name)
            if not _is_real(value) or not value > 0:
                raise ValueError(f"Settings.{name} must be a float > 0, got {value!r}")
        for name in ("tol_step", "tol_cost", "tol_vc", "tol_vb", "tol_defect", "tol_feasibility"):
            value = getattr(self, name)
            if not _is_real(value) or not value >= 0:
                raise ValueError(f"Settings.{name} must be a float >= 0, got {value!r}")
        if not self.w_tr_min <= self.w_tr <= self.w_tr_max:
            raise ValueError(
                f"Settings.w_tr must lie in [w_tr_min, w_tr_max] = [{self.w_tr_min}, {self.w_tr_max}], got {self.w_tr}"
            )
        if not (_is_real(self.tr_factor) and self.tr_factor > 1):
            raise ValueError(f"Settings.tr_factor must be a float > 1, got {self.tr_factor!r}")
        for name in ("tr_cosine", "tr_crawl_cosine", "tr_crawl_ratio"):
            value = getattr(self, name)
            if not (_is_real(value) and 0 < value < 1):
                raise ValueError(f"Settings.{name} must be a float in (0, 1), got {value!r}")
        if not (_is_real(self.tr_model_error) and self.tr_model_error > 0):
            raise ValueError(f"Settings.tr_model_error must be a float > 0, got {self.tr_model_error!r}")
        for name in ("adapt_w_tr", "tr_inputs_by_interval", "sparse_jacobians", "direct_rows", "curvature"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"Settings.{name} must be a bool, got {getattr(self, name)!r}")
        if not isinstance(self.solver, ConvexSolver):
            raise ValueError(
                f"Settings.solver must be a ConvexSolver ({', '.join(s.name for s in ConvexSolver)}), "
                f"got {self.solver!r}"
            )
        if not self.solver.available():
            raise ValueError(f"Settings.solver {self.solver.name} is not installed for CVXPY on this machine")
        if not isinstance(self.verbose, bool):
            raise ValueError(f"Settings.verbose must be a bool, got {self.verbose!r}")


#: The settings a compiled :class:`ptr.solver.Solver` is built with (the
#: convex problem, its penalties and the discretization); the others only steer
#: the loop and may change per solve (``Solver.solve(settings=...)``).
COMPILED_FIELDS = ("w_vc", "w_vb", "rk4_substeps", "solver", "solver_options", "sparse_jacobians",
                   "direct_rows", "curvature")


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
