"""The merit function PTR judges its steps on, and the subproblem's prediction of it.

    phi(z) = J(z) + mu * ( ||defect(z)||_1 + ||violation(z)||_1 )

``J`` is the true cost (the convex terms and the non-convex costs evaluated
at ``z``, normalized by the solve's cost scale), ``defect`` the scaled
multiple-shooting defects of eq. 23 and ``violation`` the scaled violations
of the linearized non-convex constraints (``max(0, g)`` for an inequality,
``|h|`` for an equality), all rows at the nodes and between them. The
subproblem's model of it at its solution is

    m(z) = J_model(z) + 0.5 ||R (z - z_ref)||^2 + mu * ( ||nu||_1 + ||zeta||_1 )

(linearized costs, the curvature term of :mod:`ptr.curvature`, the virtual
control and buffers), and ``m(z_ref) = phi(z_ref)``. The penalty ``mu`` is
set from the subproblem's multipliers, ``mu = MU_FACTOR * max |y|`` (the
exact-penalty threshold with a margin, as in Sl1QP; with a second-order
correction, the larger of its two solves'), not from the subproblem's
own large elastic weights: a step that leaves a small second-order defect is
then charged at the price the Lagrangian puts on it, and is not refused for
it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ptr.linearize import Model
from ptr.problem import ConstraintKind, Problem

#: ``mu`` over the largest multiplier.
MU_FACTOR = 2.0

#: ``mu`` at least (normalized cost per unit of scaled defect).
MU_MIN = 1e-3


class Infeasibility(NamedTuple):
    """The l1 and infinity norms of a reference's scaled defects and violations."""

    defect_l1: float
    defect_max: float
    violation_l1: float
    violation_max: float

    @property
    def l1(self) -> float:
        return self.defect_l1 + self.violation_l1


def infeasibility(problem: Problem, model: Model) -> Infeasibility:
    """The scaled defects and non-convex violations at a model's reference.

    Non-finite values propagate (``nan`` in, ``nan`` out), never vanish."""
    defect = np.abs(np.asarray(model.defect, float))
    l1 = mx = 0.0
    for con, at_nodes, between in zip(problem.nonconvex_constraints, model.constraints,
                                      model.interval_constraints, strict=True):
        for lin in (at_nodes, between):
            v = np.asarray(lin.value, float)
            if v.size:
                v = np.maximum(v, 0.0) if con.kind is ConstraintKind.INEQUALITY else np.abs(v)
                l1 += float(np.sum(v))
                mx = float(np.maximum(mx, np.max(v)))  # np.maximum keeps a NaN
    return Infeasibility(float(np.sum(defect)), float(np.max(defect)) if defect.size else 0.0, l1, mx)


def penalty_weight(duals: dict[str, np.ndarray]) -> float:
    """``mu`` from the subproblem's multipliers of its linearized rows."""
    largest = max((float(np.max(np.abs(y))) for y in duals.values() if np.size(y)), default=0.0)
    return max(MU_FACTOR * largest, MU_MIN)


def merit(cost: float, infeas: Infeasibility, mu: float) -> float:
    """``phi = J + mu * (||defect||_1 + ||violation||_1)``."""
    return cost + mu * infeas.l1
