"""Structural sparsity from the jaxpr (``ptr.sparsity``): known patterns of
small hand-written functions, each also checked against JAX's own Jacobian
at random points (its non-zeros inside the pattern, its changes inside the
curvature pattern)."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ptr  # noqa: F401 - 64-bit JAX
from ptr.sparsity import Pattern, pattern


def _rows(mask: np.ndarray) -> list[list[int]]:
    return [np.flatnonzero(r).tolist() for r in mask]


def _check_against_jax(fn: Callable, width: int, c: dict, pat: Pattern, points: int = 8) -> None:
    """At random points: ``jacfwd`` is zero outside ``pat.jacobian`` and the
    same at every point outside ``pat.curvature``."""
    rng = np.random.default_rng(7)

    def flat(z):
        return jnp.atleast_1d(fn(z, c)).reshape(-1)

    jacs = np.stack([np.asarray(jax.jacfwd(flat)(jnp.asarray(rng.normal(scale=3.0, size=width))))
                     for _ in range(points)])
    assert not np.any((jacs != 0) & ~pat.jacobian[None]), "a Jacobian non-zero outside the pattern"
    varies = np.any(jacs != jacs[:1], axis=0)
    assert not np.any(varies & ~pat.curvature), "a Jacobian entry varies outside the curvature pattern"


def _analyze(fn: Callable, width: int, c: dict | None = None) -> Pattern:
    c = {} if c is None else c
    pat = pattern(fn, width, c)
    _check_against_jax(fn, width, c, pat)
    return pat


def test_where_keeps_both_branches_and_the_jump() -> None:
    pat = _analyze(lambda z, c: jnp.where(z[0] > 0, z[1], 2.0 * z[2]), 4)
    assert _rows(pat.jacobian) == [[1, 2]]  # the condition has no derivative
    assert _rows(pat.curvature) == [[1, 2]]  # each coefficient jumps where z[0] changes sign


def test_a_branch_no_sample_takes_is_found() -> None:
    """The dependence random samples missed (``|theta| > 50``) is structural."""
    def hidden(z, c):
        return jnp.where(jnp.abs(z[2]) > 50.0, jnp.sin(z[2]), 0.0) - 1.0

    pat = _analyze(hidden, 5)
    assert _rows(pat.jacobian) == [[2]]
    assert _rows(pat.curvature) == [[2]]


def test_comparisons_floor_and_stop_gradient_pass_no_derivative() -> None:
    def fn(z, c):
        return jnp.stack([jnp.floor(z[0]) + jax.lax.stop_gradient(z[1]) + z[2],
                          z[3] * (z[4] > 0), z[3] * c["a"]])

    pat = _analyze(fn, 5, {"a": 2.0})
    assert _rows(pat.jacobian) == [[2], [3], [3]]
    # z[3]'s coefficient jumps with z[4]; times a runtime constant it is affine.
    assert _rows(pat.curvature) == [[], [3], []]


def test_cond_unions_its_branches() -> None:
    def fn(z, c):
        return jax.lax.cond(z[0] > 0, lambda: z[1] * z[2], lambda: z[3])

    pat = _analyze(fn, 5)
    assert _rows(pat.jacobian) == [[1, 2, 3]]
    assert _rows(pat.curvature) == [[1, 2, 3]]


def test_fori_loop_indexing_by_its_counter_is_unrolled_exactly() -> None:
    def fn(z, c):
        return jax.lax.fori_loop(0, 4, lambda i, acc: acc + z[i] * z[i + 1], 0.0)

    pat = _analyze(fn, 7)
    assert _rows(pat.jacobian) == [[0, 1, 2, 3, 4]]
    assert _rows(pat.curvature) == [[0, 1, 2, 3, 4]]


def test_scan_carries_dependences_to_a_fixed_point() -> None:
    def fn(z, c):
        def step(carry, x):
            a, b = carry
            return (b, a + x), a * 2.0

        (a, b), ys = jax.lax.scan(step, (z[0], z[1]), z[2:5])
        return jnp.concatenate([jnp.stack([a, b]), ys])

    pat = _analyze(fn, 6)
    assert pat.jacobian[:, 5].sum() == 0  # z[5] is read by nothing
    assert set(pat.jacobian_columns) == {0, 1, 2, 3, 4}
    assert not pat.curvature.any()  # a linear recurrence


def test_while_loop_with_a_state_dependent_trip_count() -> None:
    def fn(z, c):
        def body(state):
            k, x = state
            return k + 1, x * 0.5

        return jax.lax.while_loop(lambda s: (s[0] < 20) & (s[1] > z[1]), body, (0, z[0]))[1]

    pat = _analyze(fn, 3)
    assert _rows(pat.jacobian) == [[0]]
    assert _rows(pat.curvature) == [[0]]  # the slope 0.5**k jumps with z[1]


def test_integer_and_constant_gather_indexing_is_exact() -> None:
    def fn(z, c):
        return jnp.concatenate([z[3][None], z[jnp.array([1, 4])], z[::2][1:2], jnp.flip(z)[:1]])

    pat = _analyze(fn, 6)
    assert _rows(pat.jacobian) == [[3], [1], [4], [2], [5]]
    assert not pat.curvature.any()


def test_a_runtime_index_may_read_any_element() -> None:
    pat = _analyze(lambda z, c: z[c["i"]] + 0.0 * z[0], 4, {"i": np.int64(2)})
    assert _rows(pat.jacobian) == [[0, 1, 2, 3]]


def test_matmul_with_a_constant_matrix_and_a_bilinear_form() -> None:
    A = jnp.array([[1.0, 0.0, 0.0], [0.0, 2.0, 3.0]])

    def fn(z, c):
        return jnp.concatenate([A @ z[:3], (z[:2] @ z[2:4])[None], (c["M"] @ z[4:6])])

    pat = _analyze(fn, 7, {"M": np.ones((2, 2))})
    assert _rows(pat.jacobian) == [[0], [1, 2], [0, 1, 2, 3], [4, 5], [4, 5]]
    assert _rows(pat.curvature) == [[], [], [0, 1, 2, 3], [], []]


def test_custom_jvp_functions() -> None:
    @jax.custom_jvp
    def straight_through(x):
        return jnp.round(x)

    straight_through.defjvp(lambda primals, tangents: (straight_through(primals[0]), tangents[0]))

    def fn(z, c):
        return jnp.stack([jax.nn.relu(z[0]), jax.nn.softplus(z[1]) * z[2], straight_through(z[3])])

    pat = _analyze(fn, 5)
    assert _rows(pat.jacobian) == [[0], [1, 2], [3]]
    assert _rows(pat.curvature) == [[0], [1, 2], [3]]  # a custom rule's slope is taken as varying


def test_an_unknown_primitive_is_dense_and_named() -> None:
    A = jnp.array([[2.0, 1.0], [1.0, 3.0]])
    pat = _analyze(lambda z, c: jnp.linalg.solve(A, z[1:3]) + z[0], 4)
    assert "custom_linear_solve" in pat.dense_primitives
    assert _rows(pat.jacobian) == [[0, 1, 2], [0, 1, 2]]


@pytest.mark.parametrize("kind", ["pad", "dynamic_update", "scatter_add", "cumsum", "sort", "max"])
def test_more_data_movements(kind: str) -> None:
    def fn(z, c):
        if kind == "pad":
            return jnp.pad(z[:2], (1, 1), constant_values=3.0) * z[2]
        if kind == "dynamic_update":
            return jax.lax.dynamic_update_slice(z[:4], z[4:5] ** 2, (1,))
        if kind == "scatter_add":
            return jnp.zeros(3).at[jnp.array([0, 0, 2])].add(z[:3])
        if kind == "cumsum":
            return jnp.cumsum(z[:3])
        if kind == "sort":
            return jnp.sort(z[:3])
        return jnp.max(z[:3]) + jnp.min(z[3:])

    pat = _analyze(fn, 5)
    expected = {
        "pad": ([[2], [0, 2], [1, 2], [2]], [[], [0, 2], [1, 2], []]),
        "dynamic_update": ([[0], [4], [2], [3]], [[], [4], [], []]),
        "scatter_add": ([[0, 1], [], [2]], [[], [], []]),
        "cumsum": ([[0], [0, 1], [0, 1, 2]], [[], [], []]),
        "sort": ([[0, 1, 2]] * 3, [[0, 1, 2]] * 3),
        "max": ([[0, 1, 2, 3, 4]], [[0, 1, 2, 3, 4]]),
    }[kind]
    assert (_rows(pat.jacobian), _rows(pat.curvature)) == expected


def test_a_table_computed_by_a_loop_is_folded_into_exact_indices() -> None:
    def fn(z, c):
        table = jax.lax.fori_loop(0, 3, lambda i, t: t.at[i].set(2 - i), jnp.zeros(3, int))  # [2, 1, 0]
        return z[table[0]] + z[table[2]] * c["a"]

    pat = _analyze(fn, 4, {"a": 1.5})
    assert _rows(pat.jacobian) == [[0, 2]]


def test_a_batched_contraction_keeps_each_batch_apart() -> None:
    A = jnp.array([[[1.0, 0.0, 2.0], [0.0, 0.0, 1.0]], [[0.0, 3.0, 0.0], [1.0, 1.0, 0.0]]])  # [batch, i, j]

    def fn(z, c):
        Z = z[:6].reshape(2, 3)
        return jnp.concatenate([jnp.einsum("bij,bj->bi", A, Z).reshape(-1), jnp.einsum("bj,bj->b", Z, Z)])

    pat = _analyze(fn, 7)
    assert _rows(pat.jacobian) == [[0, 2], [2], [4], [3, 4], [0, 1, 2], [3, 4, 5]]
    assert _rows(pat.curvature) == [[], [], [], [], [0, 1, 2], [3, 4, 5]]
