"""``ptr.cvx_values``: several expressions' values in one pass, bit for bit CVXPY's ``.value``;
and the direct path's primal-only unpacking, bit for bit CVXPY's whole ``unpack_results``."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

import ptr
from problems import unicycle_obstacles
from ptr.cvx_values import ExpressionValues


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _expressions():
    rng = np.random.default_rng(3)
    x, y = cp.Variable((4, 3)), cp.Variable(5)
    w = cp.Parameter((4, 3), nonneg=True)
    r = cp.Parameter((4, 3))
    k = cp.Parameter(nonneg=True)
    shared = cp.sum_squares(cp.multiply(w, x) - r)
    exprs = [
        shared,
        shared + k * cp.norm1(y) + cp.sum(x[1:, ::2]) + cp.Constant(0.0),
        cp.norm1(y),
        cp.sum(cp.hstack([cp.sum(y), cp.norm1(y[:2])])),
        0.5 * cp.sum_squares(y) + cp.max(x) - cp.norm(x, "fro") + cp.quad_over_lin(y, 2.0),
        cp.sum(cp.multiply(rng.normal(size=(4, 3)), x)) + cp.reshape(y, (5, 1), order="C")[2, 0],
        cp.Constant(1.5),
        cp.sum(x) + cp.sum(x[:0, :]),  # a zero-sized part
        cp.lambda_max(cp.reshape(x[:3, :], (3, 3), order="F") + cp.reshape(x[:3, :], (3, 3), order="F").T),
    ]
    return (x, y, w, r, k), exprs


def test_values_are_those_of_cvxpy_bit_for_bit() -> None:
    (x, y, w, r, k), exprs = _expressions()
    rng = np.random.default_rng(0)
    values = ExpressionValues(exprs)
    for _ in range(3):
        x.value, y.value = rng.normal(size=(4, 3)), rng.normal(size=5)
        w.value, r.value, k.value = rng.uniform(0.1, 2.0, (4, 3)), rng.normal(size=(4, 3)), rng.uniform(0.0, 3.0)
        got = values.values()
        want = [e.value for e in exprs]
        assert all(_same(g, v) for g, v in zip(got, want, strict=True))
        assert all(g is not None for g in got)


def test_missing_values_give_none_where_cvxpy_does() -> None:
    (x, y, w, r, k), exprs = _expressions()
    values = ExpressionValues(exprs)
    x.value, y.value = np.ones((4, 3)), np.ones(5)
    w.value, r.value = np.ones((4, 3)), np.zeros((4, 3))  # k has no value
    got, want = values.values(), [e.value for e in exprs]
    assert got[1] is None and want[1] is None
    assert all(_same(g, v) for g, v in zip(got, want, strict=True))
    y.value = None  # a variable without a value
    k.value = 1.0
    got, want = values.values(), [e.value for e in exprs]
    assert got[2] is None and got[1] is None
    assert all(_same(g, v) for g, v in zip(got, want, strict=True))


@pytest.mark.parametrize("make", [unicycle_obstacles.make])
def test_primal_only_unpack_gives_the_iterates_of_the_full_unpack(make) -> None:
    """The direct path's shortcut (variables only) against CVXPY's whole
    ``unpack_results``: the same iterates and records, to the bit."""
    problem = make()
    settings = ptr.Settings(max_iterations=6, verbose=False)
    fast, chain, full = (ptr.Solver(problem, settings) for _ in range(3))
    assert fast.subproblem.direct
    chain.subproblem._primal_map = []  # no reshapes: the chain's own inversion, without duals
    full.subproblem.primal_only_unpack = False
    a, b, c = fast.solve(), full.solve(), chain.solve()
    assert fast.subproblem._primal_map  # the reshapes were found and used
    assert a.iterations == b.iterations == c.iterations > 1
    assert any(r.corrected for r in a.history)  # second-order corrections were solved too
    for other in (b, c):
        for name in ("X", "U", "s", "p"):
            assert _same(getattr(a, name), getattr(other, name)), name
        for ra, rb in zip(a.history, other.history, strict=True):
            assert (ra.accepted, ra.corrected) == (rb.accepted, rb.corrected)
            assert all(_same(getattr(ra, f), getattr(rb, f))
                       for f in ("cost", "merit", "predicted", "rho", "vc", "vb"))
