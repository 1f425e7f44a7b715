"""Which columns of the linearized model can be non-zero.

Every linearization row of the subproblem (the discretized dynamics, eq. 23,
and each non-convex constraint or cost) multiplies a packed vector of scaled
variables: ``(x_k, u_k, u_{k+1}, s_k, p)`` per interval or ``(x_k, u_k, p)``
per node. Most functions use only part of it: an obstacle keep-out reads the
position only, a UGV's dynamics never read the static parameters. The
subproblem gives a CVXPY parameter only to the columns a function can use.
That matters because CVXPY's compile time and memory grow with the
number of parameter entries times the number of variables: on the UGV problem
(26) the dense layout had 59 000 parameter entries, 4.8 GB and 28 s to compile.

The columns are found numerically: the union of the non-zero (or non-finite)
Jacobian columns at the guess and at a few random points of the scaled box
(every variable at ``center +- scale``). A function whose dependence on a
variable vanishes at all of them (a branch of ``jnp.where`` never taken
there) would be linearized wrongly. Every iteration checks the columns it
left out are still exactly zero, and stops the solve with a message naming
the function and the variable if they are not
(:attr:`ptr.settings.Settings.sparse_jacobians` turns the whole thing off).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ptr.problem import Problem


@dataclass(frozen=True)
class Columns:
    """Active columns of one block of linearization rows.

    Attributes:
        name: the function (``"dynamics"``, a constraint or cost name, with
            ``nodes``/``between`` for constraints).
        active: indices of the columns that get a parameter.
        width: the packed width (``nz`` or ``nzn``).
        labels: a name per column (``x[0]``, ``u_next[1]``, ``s``, ``p[3]``).
    """

    name: str
    active: np.ndarray
    width: int
    labels: tuple[str, ...]

    @property
    def dense(self) -> bool:
        return self.active.size == self.width

    def dropped_nonzero(self, coeff: np.ndarray) -> str | None:
        """The label of a left-out column of ``coeff`` that is not zero, if any."""
        if self.dense or coeff.size == 0:
            return None
        mask = np.ones(self.width, bool)
        mask[self.active] = False
        bad = np.flatnonzero(np.any(coeff[:, mask] != 0.0, axis=0))
        return self.labels[np.flatnonzero(mask)[bad[0]]] if bad.size else None


def interval_labels(problem: Problem) -> tuple[str, ...]:
    """Names of the packed interval columns ``(x_k, u_k, u_{k+1}, s_k, p)``."""
    nx, nu, n_p = problem.nx, problem.nu, problem.n_params
    return (
        *(f"x[{i}]" for i in range(nx)), *(f"u[{i}]" for i in range(nu)),
        *(f"u_next[{i}]" for i in range(nu)), "s", *(f"p[{i}]" for i in range(n_p)),
    )


def node_labels(problem: Problem) -> tuple[str, ...]:
    """Names of the packed node columns ``(x_k, u_k, p)``."""
    nx, nu, n_p = problem.nx, problem.nu, problem.n_params
    return (*(f"x[{i}]" for i in range(nx)), *(f"u[{i}]" for i in range(nu)), *(f"p[{i}]" for i in range(n_p)))


def used_columns(coeffs: Iterable[np.ndarray], width: int) -> np.ndarray:
    """Indices of the columns that are non-zero or non-finite in any of ``coeffs``."""
    used = np.zeros(width, bool)
    for c in coeffs:
        c = np.asarray(c)
        if c.size:
            used |= np.any((c != 0.0) | ~np.isfinite(c), axis=0)
    return np.flatnonzero(used)


def dense_columns(name: str, labels: Sequence[str]) -> Columns:
    """Every column active (``Settings.sparse_jacobians`` off)."""
    return Columns(name, np.arange(len(labels)), len(labels), tuple(labels))


def varying_columns(blocks: Iterable[Sequence[np.ndarray]], width: int) -> np.ndarray:
    """Indices of the columns whose coefficients differ between the samples of
    some block (``blocks``: per block of rows, its coefficients at each
    sample): the columns some function is not affine in, where its Hessian
    can be non-zero (:mod:`ptr.curvature`)."""
    varying = np.zeros(width, bool)
    for samples in blocks:
        arrays = [np.asarray(c, float) for c in samples]
        if not arrays or not arrays[0].size:
            continue
        stack = np.stack(arrays)  # [samples, R, width]
        spread = np.max(stack, axis=0) - np.min(stack, axis=0)
        size = np.maximum(np.max(np.abs(stack), axis=0), 1.0)
        varying |= np.any((spread > 1e-12 * size) | ~np.isfinite(spread), axis=0)
    return np.flatnonzero(varying)
