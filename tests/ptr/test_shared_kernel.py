"""Constraints sharing one kernel (``ptr.linearize.SharedKernel``): the model
and the Hessian of the Lagrangian trace a family's kernel once, and give what
the same constraints written one by one give; the Hessian against
``jax.hessian`` of the constraints themselves."""

from __future__ import annotations

from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ptr
from ptr.curvature import Multipliers, make_lagrangian_hessian
from ptr.linearize import SharedKernel, kernel_families, make_model
from ptr.scaling import make_scaling

N, NX, NU, NP = 6, 2, 1, 4
NZ = NX + 2 * NU + 1 + NP
TRACES = {"kernel": 0}

#: Per member: targets (any count), parameter indices, window nodes, scale.
MEMBERS = (
    (np.array([0.3, -0.7, 1.1]), np.array([0, 1, 2]), (0, 3), 1.0),
    (np.array([0.5, 2.0]), np.array([3, 1]), (2, 4), 2.0),  # overlaps the first on interval 2
    (np.array([-0.4]), np.array([2]), (4, 6), 0.5),
)


def kernel(data, x, u, u_next, s, p, c):
    """``[2, n]`` flattened, non-linear in every argument; any ``n``."""
    if isinstance(x, jax.core.Tracer):
        TRACES["kernel"] += 1
    q, ids = data
    a = jnp.sin(x[0] * q) + s * u_next[0] ** 2 * p[ids]
    b = x[1] * u[0] * jnp.cos(q * s) - p[ids] ** 3 + jnp.exp(0.1 * x[0] * x[1])
    return jnp.stack([a, b]).reshape(-1)


def _problem(shared: bool, members=MEMBERS) -> ptr.Problem:
    n_max = max(q.size for q, *_ in members)
    cons = []
    for i, (q, ids, (k1, k2), scale) in enumerate(members):
        if shared:
            n = q.size
            pad = (np.concatenate([q, np.repeat(q[:1], n_max - n)]),
                   np.concatenate([ids, np.repeat(ids[:1], n_max - n)]))
            fn = SharedKernel(kernel, pad, np.arange(2 * n_max).reshape(2, n_max)[:, :n].reshape(-1))
        else:
            def fn(x, u, u_next, s, p, c, data=(q, ids)):
                return kernel(data, x, u, u_next, s, p, c)
        cons.append(ptr.NonconvexConstraint(name=f"g{i}", fn=fn, nodes=list(range(k1, k2 + 1)), per_interval=True,
                                            scale=scale))
    rng = np.random.default_rng(3)
    guess = ptr.Guess(X=rng.normal(size=(N + 1, NX)), U=rng.normal(size=(N + 1, NU)), s=1.0 + rng.uniform(size=N),
                      p=rng.uniform(size=NP))
    return ptr.Problem(
        name="shared", nx=NX, nu=NU, N=N, n_params=NP,
        dynamics=lambda x, u, p, c: jnp.array([x[1], u[0] - 0.3 * jnp.sin(x[0])]),
        guess=lambda c: guess, time_mode=ptr.TimeMode.FREE_PER_INTERVAL, s_bounds=(0.1, 3.0),
        p_bounds=(np.zeros(NP), np.ones(NP)), convex_cost=lambda v: v.tf, nonconvex_constraints=tuple(cons),
    )


def _args(problem: ptr.Problem) -> tuple:
    g = problem.guess({})
    return jnp.asarray(g.X), jnp.asarray(g.U), jnp.asarray(g.s), jnp.asarray(g.p), {}


def _own_columns() -> dict:
    """Per member: x, u, u_next, s and its own parameters (sizes differ: the padding is exercised)."""
    own = {"dynamics": np.arange(NX + 2 * NU + 1)}
    for i, (_, ids, _, _) in enumerate(MEMBERS):
        own[i] = np.concatenate([np.arange(NX + 2 * NU + 1), NX + 2 * NU + 1 + np.unique(ids)])
    return own


def test_a_shared_kernel_called_directly_is_its_members_function() -> None:
    shared, plain = _problem(True), _problem(False)
    x, u, s, p = jnp.array([0.2, -1.0]), jnp.array([0.7]), jnp.array(1.3), jnp.array([0.1, 0.4, 0.6, 0.9])
    for a, b in zip(shared.nonconvex_constraints, plain.nonconvex_constraints, strict=True):
        expected = np.asarray(b.fn(x, u, -u, s, p, {}))
        np.testing.assert_allclose(np.asarray(a.fn(x, u, -u, s, p, {})), expected, rtol=1e-14)  # compiled
        traced = jax.jit(lambda x, a=a: a.fn(x, u, -u, s, p, {}))(x)  # inside a trace
        np.testing.assert_allclose(np.asarray(traced), expected, rtol=1e-14)


def test_members_of_one_kernel_and_shape_form_one_family() -> None:
    families = kernel_families(_problem(True))
    assert len(families) == 1
    (family,) = families
    assert family.members == (0, 1, 2) and family.width == 6
    assert [idx.tolist() for idx in family.intervals] == [[0, 1, 2], [2, 3], [4, 5]]
    assert family.data[0].shape == (7, 3)  # one row of (padded) data per interval
    assert not kernel_families(_problem(False))


def test_the_model_of_a_family_equals_its_members_linearized_one_by_one() -> None:
    shared, plain = _problem(True), _problem(False)
    scaling = make_scaling(plain, plain.guess({}))
    got = make_model(shared, scaling, 8)(*_args(shared))
    expected = make_model(plain, scaling, 8)(*_args(plain))
    for a, b in zip(got.interval_constraints, expected.interval_constraints, strict=True):
        for field in ("value", "coeff", "offset"):
            np.testing.assert_allclose(np.asarray(getattr(a, field)), np.asarray(getattr(b, field)), rtol=1e-12,
                                       atol=1e-13)


def test_the_family_is_traced_once_for_all_its_members() -> None:
    def traces(members) -> int:
        problem = _problem(True, members)
        scaling = make_scaling(problem, problem.guess({}))
        TRACES["kernel"] = 0
        make_model(problem, scaling, 8).lower(*_args(problem))
        return TRACES["kernel"]

    one = traces(MEMBERS[:1])
    assert one > 0 and traces(MEMBERS) == one


@pytest.mark.parametrize("shared", [True, False])
def test_the_hessian_of_a_family_is_its_members_exact_hessian(shared: bool) -> None:
    """With zero dynamics multipliers, each interval's block is the sum over
    the members imposed there of ``y . g / scale``'s Hessian (``jax.hessian``
    of the plain functions of the packed physical row), in scaled variables."""
    problem = _problem(shared)
    scaling = make_scaling(problem, problem.guess({}))
    cols = np.arange(NZ)
    hessian = make_lagrangian_hessian(problem, scaling, 8, cols, np.arange(0), _own_columns())
    rng = np.random.default_rng(7)
    between = tuple(rng.normal(size=(N, 2 * q.size)) for q, *_ in MEMBERS)
    y = Multipliers(np.zeros((N, NX)), between, tuple(np.zeros((N + 1, 2 * q.size)) for q, *_ in MEMBERS))
    H = np.asarray(hessian(*_args(problem), y).interval)
    X, U, s, p, _ = (np.asarray(a) if not isinstance(a, dict) else a for a in _args(problem))
    Dz = np.concatenate([scaling.x_scale, scaling.u_scale, scaling.u_scale, [scaling.s_scale], scaling.p_scale])
    for k in range(N):
        z = np.concatenate([X[k], U[k], U[k + 1], [s[k]], p])
        expected = np.zeros((NZ, NZ))
        for (q, ids, (k1, k2), scale), y_i in zip(MEMBERS, between, strict=True):
            if k1 <= k < k2:
                def lag(z, q=q, ids=ids, y_k=y_i[k], scale=scale):
                    return jnp.sum(y_k * kernel((q, ids), z[:2], z[2:3], z[3:4], z[4], z[5:], {})) / scale

                expected += np.asarray(jax.hessian(lag)(jnp.asarray(z)))
        np.testing.assert_allclose(H[k], expected * Dz[:, None] * Dz[None, :], rtol=1e-10, atol=1e-10)


def test_a_constraint_outside_any_interval_joins_no_family() -> None:
    problem = _problem(True)
    cons = problem.nonconvex_constraints
    lone = replace(cons[2], nodes=[6])  # no interval has both its nodes in [6]
    assert kernel_families(replace(problem, nonconvex_constraints=(cons[0], cons[1], lone)))[0].members == (0, 1)


def test_a_shared_kernel_on_a_node_constraint_is_refused_with_its_name() -> None:
    problem = _problem(True)
    cons = problem.nonconvex_constraints
    at_nodes = replace(cons[1], per_interval=False)
    with pytest.raises(ValueError, match=r"'g1'.*per_interval"):
        kernel_families(replace(problem, nonconvex_constraints=(cons[0], at_nodes)))
