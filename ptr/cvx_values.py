"""The values of a few CVXPY expressions at once, exactly as their ``.value``.

After each convex solve the subproblem reads the pieces of its objective
(:mod:`ptr.subproblem`: the cost, the convex cost, the virtual control and
buffer norms, the trust-region and curvature terms). CVXPY's ``.value``
first walks the whole expression to find its parameters, then walks it again
to evaluate it, and each piece shares subexpressions with the others (the
convex cost is part of the cost). :class:`ExpressionValues` walks the trees
once, at build time, into one post-order list of their distinct nodes, and
then evaluates each node once per call with the atom's own ``numeric`` on
its arguments' values: the arithmetic CVXPY's ``Atom._value_impl`` does, on
the same arrays, so the values are the same to the bit (tested).
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np
from cvxpy.atoms.atom import Atom


def _expanded(node: Any) -> bool:
    """Whether ``node`` is evaluated here from its arguments: an atom whose
    evaluation is CVXPY's generic one (others, leaves included, are asked for
    their own value)."""
    return isinstance(node, Atom) and type(node)._value_impl is Atom._value_impl


class ExpressionValues:
    """``values()``: the ``.value`` of each of ``exprs``, in order (``None``
    where CVXPY's would be ``None``: a parameter or variable without a value)."""

    def __init__(self, exprs: list[Any]) -> None:
        self.exprs = list(exprs)
        #: Post-order distinct nodes: (node, indices of its arguments in this list, or None for a leaf).
        self._nodes: list[tuple[Any, tuple[int, ...] | None]] = []
        index: dict[int, int] = {}

        def visit(node: Any) -> int:
            if id(node) in index:
                return index[id(node)]
            args = tuple(visit(a) for a in node.args) if _expanded(node) else None
            index[id(node)] = len(self._nodes)
            self._nodes.append((node, args))
            return index[id(node)]

        #: Per expression: its node (None: not a CVXPY expression) and the parameters its value needs.
        self._tops: list[tuple[int | None, list[cp.Parameter]]] = []
        for expr in self.exprs:
            if not isinstance(expr, cp.Expression):
                self._tops.append((None, []))
                continue
            # An atom overriding ``value`` (not ``_value_impl``) is evaluated by it at the top, as CVXPY does.
            own_value = isinstance(expr, Atom) and type(expr).value is not Atom.value
            if own_value:
                self._tops.append((None, []))
            else:
                self._tops.append((visit(expr), expr.parameters() if isinstance(expr, Atom) else []))

    def values(self) -> list[Any]:
        vals: list[Any] = [None] * len(self._nodes)
        done = [False] * len(self._nodes)

        def value(i: int) -> Any:
            # Nodes come in post-order: a node's arguments are evaluated before it.
            if not done[i]:
                node, args = self._nodes[i]
                if args is None:
                    vals[i] = node._value_impl()
                elif 0 in node.shape:
                    vals[i] = np.array([])
                else:
                    arg_values = [value(a) for a in args]
                    if any(v is None for v in arg_values) and not node.is_constant():
                        vals[i] = None
                    else:
                        vals[i] = node.numeric(arg_values)
                done[i] = True
            return vals[i]

        out = []
        for expr, (top, params) in zip(self.exprs, self._tops, strict=True):
            if top is None:
                out.append(expr.value if isinstance(expr, cp.Expression) else expr)
            elif any(p.value is None for p in params):
                out.append(None)
            else:
                out.append(value(top))
        return out
