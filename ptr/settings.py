"""PTR settings: frozen, keyword-only dataclasses, validated on construction.

Every default lives here. An invalid value raises ``ValueError`` naming the
field and the value it got. :class:`Settings` holds what the subproblem is
compiled with, the tolerances and the iteration cap; the rule that accepts
steps and adapts the trust region is its own small object,
:class:`TrustRegion` (``Settings.trust_region``).
"""

from __future__ import annotations

import dataclasses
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


#: Field metadata of the settings a compiled :class:`ptr.solver.Solver` is built with.
_COMPILED = {"compiled": True}


class TrustMetric(enum.Enum):
    """How the soft trust region measures a step (:mod:`ptr.curvature`).

    DYNAMICS: ``diag(J^T J)`` of the scaled dynamics rows (Gauss-Newton): each
        variable weighed by how far it moves the interval's end state.
    IDENTITY: the scaled variables' own Euclidean norm (plain PTR).
    """

    DYNAMICS = "dynamics"
    IDENTITY = "identity"


#: The least the rule scales the curvature term by.
CURVATURE_WEIGHT_MIN = 1e-6


@dataclass(frozen=True, kw_only=True)
class TrustRegion:
    """The acceptance test and the trust-region rule of the PTR loop (SCvx's ratio test).

    Each subproblem's step is judged on the true, nonlinear merit function
    ``phi = J + mu * (||defect||_1 + ||violation||_1)`` (:mod:`ptr.merit`)
    by the ratio of the actual to the predicted decrease,
    ``rho = (phi(ref) - phi(new)) / (phi(ref) - model(new))``:

    * ``rho < accept``: the model lied; reject the step, multiply the weight by
      ``factor**2`` and solve again from the same reference;
    * ``accept <= rho < shrink``: accept, multiply the weight by ``factor``;
    * ``shrink <= rho < grow``: accept, keep the weight;
    * ``rho >= grow``: accept, divide the weight by ``factor``.

    Before judging a step whose ``rho < grow``, a second-order correction is
    tried (``second_order_correction``): the same subproblem is solved again
    with its linearized rows shifted by the error the step itself revealed,
    which removes the step's own second-order defect; the corrected step is
    kept if it scores better.

    A step the ratio test refuses is still accepted, as if its ratio were
    below ``shrink`` (the weight grows by ``factor``), when it is
    *non-monotone acceptable* (Toint's non-monotone trust region): measured
    from the worst merit of the current reference and the ``memory`` before
    it, its ratio is at least ``shrink``, and it meets its linearization
    (virtual control and buffers within ``tol_virtual``: a step that leans
    on them is moving away from feasibility, which a non-monotone test must
    not excuse). Near a solution the l1 merit charges
    every step for the second-order defects it leaves, a few times its
    predicted decrease in long flat valleys; the worse references of the
    last few iterations absorb that noise where the monotone test turns the
    step down and stiffens the trust region. ``memory = 0`` is the monotone
    test.

    Attributes:
        w_tr: the starting weight of the soft trust region
            ``w_tr * ||z_hat - z_hat_ref||_M^2`` (:mod:`ptr.curvature` says
            which metric ``M``), in units of the normalized cost.
        accept, shrink, grow: the ratio thresholds, ``accept < shrink < grow``.
        factor: the factor the weight changes by (> 1).
        w_tr_min, w_tr_max: the range of the weight; a step rejected at
            ``w_tr_max`` ends the solve as ``Status.STALLED``.
        second_order_correction: try the corrected step (one more convex solve).
        metric: how the trust region measures a step (:class:`TrustMetric`).
        memory: earlier references the non-monotone test looks back over
            (0: the monotone test).
        dilation: the weight of the time dilation's own trust term
            (free final time only; :func:`ptr.curvature.with_dilation_term`):
            changing an interval's dilation by the fraction ``r`` of the
            reference's mean dilation adds ``w_tr * dilation * r^2`` to the
            trust region (0: none, the metric alone).
        final_time: the weight of the final time's own trust term (free
            final time only; :func:`ptr.curvature.final_time_weight`):
            changing ``t_f`` by the fraction ``r`` of the reference's adds
            ``w_tr * final_time * N * r^2`` (the dilation term's charge for
            the same change spread evenly), and moving time between
            intervals costs nothing extra. The term is in the subproblem
            only when the Solver is built with a weight > 0 (0, the default: none; 3 or 10
            help minimum-time problems from crude guesses, and both fail
            on others: docs/ptr.md, "Why this rule").
    """

    w_tr: float = 1e-2
    accept: float = 1e-2
    shrink: float = 0.25
    grow: float = 0.7
    factor: float = 2.0
    w_tr_min: float = 1e-6
    w_tr_max: float = 1e6
    second_order_correction: bool = True
    metric: TrustMetric = TrustMetric.DYNAMICS
    memory: int = 5
    dilation: float = 0.0
    final_time: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.metric, TrustMetric):
            raise ValueError(f"TrustRegion.metric must be a ptr.TrustMetric, got {self.metric!r}")
        for name in ("w_tr", "factor", "w_tr_min", "w_tr_max"):
            if not _is_real(getattr(self, name)) or not getattr(self, name) > 0:
                raise ValueError(f"TrustRegion.{name} must be a float > 0, got {getattr(self, name)!r}")
        if not self.factor > 1:
            raise ValueError(f"TrustRegion.factor must be > 1, got {self.factor!r}")
        if not self.w_tr_min <= self.w_tr <= self.w_tr_max:
            raise ValueError(
                f"TrustRegion.w_tr must lie in [w_tr_min, w_tr_max] = [{self.w_tr_min}, {self.w_tr_max}], "
                f"got {self.w_tr}"
            )
        for name in ("accept", "shrink", "grow"):
            if not _is_real(getattr(self, name)):
                raise ValueError(f"TrustRegion.{name} must be a float, got {getattr(self, name)!r}")
        if not 0 <= self.accept < self.shrink < self.grow < 1:
            raise ValueError(
                "TrustRegion thresholds must satisfy 0 <= accept < shrink < grow < 1, got "
                f"{self.accept}, {self.shrink}, {self.grow}"
            )
        for name in ("dilation", "final_time"):
            if not _is_real(getattr(self, name)) or not getattr(self, name) >= 0:
                raise ValueError(f"TrustRegion.{name} must be a float >= 0, got {getattr(self, name)!r}")
        if not isinstance(self.memory, int) or isinstance(self.memory, bool) or self.memory < 0:
            raise ValueError(f"TrustRegion.memory must be an int >= 0, got {self.memory!r}")
        if not isinstance(self.second_order_correction, bool):
            raise ValueError(
                f"TrustRegion.second_order_correction must be a bool, got {self.second_order_correction!r}"
            )

    def judge(self, rho: float, w_tr: float, curvature: float = 1.0) -> tuple[bool, float, float]:
        """``(accepted, next weight, next curvature weight)`` for a step of
        ratio ``rho`` taken with trust-region weight ``w_tr`` and the curvature
        term scaled by ``curvature`` (in ``(0, 1]``, :mod:`ptr.curvature`).

        The curvature is a model term the rule trusts like the rest: once the
        weight is at ``w_tr_min`` and steps still do better than ``grow``
        predicts, the convexified curvature is what holds them back (it
        overstates the curvature along some directions), and it is relaxed by
        ``factor``; any step that is not accepted with ``rho >= shrink`` gives
        it back in full."""
        if not rho >= self.accept:  # NaN included
            return False, min(w_tr * self.factor**2, self.w_tr_max), 1.0
        if rho < self.shrink:
            return True, min(w_tr * self.factor, self.w_tr_max), 1.0
        if rho >= self.grow:
            if w_tr > self.w_tr_min:
                return True, max(w_tr / self.factor, self.w_tr_min), curvature
            return True, w_tr, max(curvature / self.factor, CURVATURE_WEIGHT_MIN)
        return True, w_tr, curvature

    def nonmonotone(self, rho_worst: float, w_tr: float) -> tuple[bool, float, float]:
        """``(accepted, next weight, next curvature weight)`` for a step the
        ratio test refused, given its ratio ``rho_worst`` measured from the
        worst of the current reference and the ``memory`` before it (the
        caller checks that it meets its linearization): accepted when ``rho_worst >= shrink``, with
        the weight of a poor step."""
        if self.memory > 0 and rho_worst >= self.shrink:
            return True, min(w_tr * self.factor, self.w_tr_max), 1.0
        return False, min(w_tr * self.factor**2, self.w_tr_max), 1.0

    def wants_correction(self, rho: float) -> bool:
        """Whether a step of ratio ``rho`` is worth a second-order correction."""
        return self.second_order_correction and not rho >= self.grow


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Settings of a PTR solve.

    Attributes:
        max_iterations: PTR iterations at most (a rejected step counts as one).
        trust_region: the acceptance test and trust-region rule (:class:`TrustRegion`).
        tol_optimality: converged when, at an accepted step, the decrease of
            the merit function the subproblem predicted is at most this,
            relative to ``max(1, |J|)`` of the normalized cost, ...
        tol_defect: ... the scaled multiple-shooting dynamics defect of the
            new reference is at most this (infinity norm), ...
        tol_feasibility: ... the largest violation of a non-convex constraint
            at it (in its scaled units) is at most this, ...
        tol_virtual: ... and the subproblem's largest virtual control and
            virtual buffer (scaled, infinity norm) are at most this.
        w_vc, w_vb: weights of the exact l1 penalties on the subproblem's
            virtual control and virtual buffers, in units of the normalized
            cost (:attr:`ptr.result.Result.cost_scale`): large enough that
            the subproblem meets its linearized rows whenever it can.
        curvature: add the convexified curvature of the Lagrangian to the
            subproblem (:mod:`ptr.curvature`): the second-order term that
            lets PTR converge like SQP rather than at the trust region's pace.
        rk4_substeps: RK4 steps per interval in the discretization (eq. 23).
        sparse_jacobians: give subproblem parameters only to the columns of
            each linearization that can be non-zero, found from its JAX
            program when the Solver is built (:mod:`ptr.structure`).
        direct_rows: with Clarabel, keep the rows that change every iteration
            out of CVXPY and stack them straight onto its conic data
            (:mod:`ptr.assembly`). Other backends always take the CVXPY path.
        screen_rows: with the direct rows, give Clarabel only the linearized
            inequality rows a step could reach from the reference (a bound
            from the last step's length); after the solve every row left out
            is evaluated at the solution and, if one is violated, put back and
            the subproblem solved again: the solution meets every row, as
            without screening, and a left-out row's multiplier is 0.
        refinement_on_demand: with the direct rows, solve without Clarabel's
            iterative refinement until a subproblem of the PTR solve does not
            end ``Solved``, then with it to the solve's end
            (:class:`ptr.subproblem.Subproblem`): 0.56 of Clarabel's time on
            the UGV plans, whose subproblems never need it. Off by default:
            ``Solved`` without refinement is not always accurate enough (a
            unicycle from a guess 60 rad off then stalls; benchmarks/README.md,
            section 24). ``iterative_refinement_enable`` in ``solver_options``
            overrides it.
        solver: convex backend.
        solver_options: passed to the backend.
        verbose: print the iteration table.
    """

    max_iterations: int = 500
    trust_region: TrustRegion = field(default_factory=TrustRegion)
    tol_optimality: float = 1e-10
    tol_defect: float = 1e-6
    tol_feasibility: float = 1e-6
    tol_virtual: float = 1e-7
    w_vc: float = field(default=1e2, metadata=_COMPILED)
    w_vb: float = field(default=1e2, metadata=_COMPILED)
    curvature: bool = field(default=True, metadata=_COMPILED)
    rk4_substeps: int = field(default=10, metadata=_COMPILED)
    sparse_jacobians: bool = field(default=True, metadata=_COMPILED)
    direct_rows: bool = field(default=True, metadata=_COMPILED)
    screen_rows: bool = field(default=True, metadata=_COMPILED)
    refinement_on_demand: bool = field(default=False, metadata=_COMPILED)
    solver: ConvexSolver = field(default=ConvexSolver.CLARABEL, metadata=_COMPILED)
    solver_options: Mapping[str, Any] = field(default_factory=dict, metadata=_COMPILED)
    verbose: bool = True

    def __post_init__(self) -> None:
        for name in ("max_iterations", "rk4_substeps"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"Settings.{name} must be an int >= 1, got {value!r}")
        for name in ("w_vc", "w_vb"):
            value = getattr(self, name)
            if not _is_real(value) or not value > 0:
                raise ValueError(f"Settings.{name} must be a float > 0, got {value!r}")
        for name in ("tol_optimality", "tol_defect", "tol_feasibility", "tol_virtual"):
            value = getattr(self, name)
            if not _is_real(value) or not value >= 0:
                raise ValueError(f"Settings.{name} must be a float >= 0, got {value!r}")
        if not isinstance(self.trust_region, TrustRegion):
            raise ValueError(f"Settings.trust_region must be a ptr.TrustRegion, got {self.trust_region!r}")
        for name in ("curvature", "sparse_jacobians", "direct_rows", "screen_rows", "refinement_on_demand", "verbose"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"Settings.{name} must be a bool, got {getattr(self, name)!r}")
        if not isinstance(self.solver, ConvexSolver):
            raise ValueError(
                f"Settings.solver must be a ConvexSolver ({', '.join(s.name for s in ConvexSolver)}), "
                f"got {self.solver!r}"
            )
        if not isinstance(self.solver_options, Mapping):
            raise ValueError(f"Settings.solver_options must be a mapping, got {self.solver_options!r}")


#: The settings a compiled :class:`ptr.solver.Solver` is built with (the
#: convex problem, its penalties and the discretization); the others only steer
#: the loop and may change per solve (``Solver.solve(settings=...)``).
COMPILED_FIELDS = tuple(f.name for f in dataclasses.fields(Settings) if f.metadata.get("compiled"))


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
