"""Structural sparsity of a function of one packed vector, read from its jaxpr.

The subproblem gives a CVXPY parameter only to the columns of the packed
``(x_k, u_k, u_{k+1}, s_k, p)`` (or ``(x_k, u_k, p)``) a linearization
(eq. 23 and the non-convex constraints and costs) can use, and the
curvature of the Lagrangian (:mod:`ptr.curvature`) differentiates only the
columns some function is not affine in. Both sets are read here from the
function's JAX program: a small interpreter walks the jaxpr of
``fn(z, constants)`` and carries, for every element of every intermediate
array, three sets of columns of ``z`` (boolean masks over the columns):

* ``V``, the columns its *value* can depend on;
* ``G``, the columns its *derivative* can be non-zero in (a subset of ``V``:
  a comparison, ``floor``, ``sign``, an integer or ``stop_gradient`` passes
  its value on but no derivative);
* ``N``, the columns its derivative can *vary* in, i.e. where the function
  is not affine (a subset of ``G``: a sum keeps its operands' sets, a product
  adds one factor's ``G`` where the other factor's value depends on ``z``,
  ``sin`` turns its ``G`` into ``N``; a ``jnp.where`` whose condition depends
  on ``z`` adds its branches' ``G``, since the derivative jumps where the
  condition flips).

The analysis is structural: both branches of a ``select_n``/``cond`` are
kept, an index that is not a constant makes an element depend on every
element it could read, loops are unrolled when short and iterated to a fixed
point otherwise. It can only over-approximate: the derivative JAX computes
at any point has its non-zeros in ``G`` (up to ``0 * inf`` from a
singularity elsewhere), and varies only in ``N``. Values known when the
program is traced (the jaxpr's literals and constants, e.g. a constant index
array or a constant 0/1 mask) are folded, so a gather with constant indices
or a product with a constant zero is exact. The runtime constants are
inputs of unknown value: the sets hold for any constants.

A primitive the interpreter does not know is treated densely (every output
element depends on every input element, and is not affine in any column it
depends on), and named in :attr:`Pattern.dense_primitives`. Sub-programs
(``jit``, ``cond``, ``scan``, ``while``, ``remat``, ``custom_jvp``,
``custom_vjp``) are analyzed recursively; for a custom derivative rule the
analysis assumes only that the derivative of an output can be non-zero in
the columns its *value* depends on (a straight-through rule is covered).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend import core as jcore

#: The channels of a dependency array ``[*shape, 3, width]``: value, derivative, non-affine.
V, G, N = 0, 1, 2
#: A scan is iterated to a fixed point (its sets for any trip count); if an index
#: in its body was then unknown (a loop counter, a slice of ``xs``), it is unrolled
#: instead (exact, with the counter known at each step) when its trip count times
#: its body's equations is at most this.
UNROLL_BUDGET = 4000
#: Values with more elements than this are not folded at analysis time.
FOLD_LIMIT = 1_000_000


class Pattern(NamedTuple):
    """The structure of ``fn(z, constants) -> out[m]`` in the columns of ``z[width]``.

    Attributes:
        jacobian: ``[m, width]``: where ``d out / d z`` can be non-zero.
        curvature: ``[m, width]``: where ``d out / d z`` can vary (the
            columns in which an output is not affine).
        dense_primitives: primitives treated densely (unknown to the analysis).
    """

    jacobian: np.ndarray
    curvature: np.ndarray
    dense_primitives: frozenset[str]

    @property
    def jacobian_columns(self) -> np.ndarray:
        """Columns some output can depend on (the union over the outputs)."""
        return np.flatnonzero(self.jacobian.any(axis=0))

    @property
    def curvature_columns(self) -> np.ndarray:
        """Columns some output is not affine in."""
        return np.flatnonzero(self.curvature.any(axis=0))


class _Info(NamedTuple):
    """What the analysis knows of one array: ``deps`` (``[*shape, 3, width]``
    bool, ``None``: depends on no column) and ``known`` (its value, when it
    depends neither on ``z`` nor on the runtime constants)."""

    deps: np.ndarray | None
    known: np.ndarray | None


def pattern(fn: Callable[[jax.Array, Mapping[str, Any]], jax.Array], width: int,
            constants: Mapping[str, Any]) -> Pattern:
    """The :class:`Pattern` of ``fn(z, constants)`` (flattened to 1-D) in ``z[width]``.

    ``constants`` fix only the shapes and dtypes of the runtime constants;
    their values are not used (the pattern holds for any)."""

    def flat(z: jax.Array, c: Mapping[str, Any]) -> jax.Array:
        return jnp.atleast_1d(jnp.asarray(fn(z, c))).reshape(-1)

    closed = jax.make_jaxpr(flat)(jnp.zeros(width, jnp.float64), constants)
    analysis = _Analysis(width)
    eye = np.zeros((width, 3, width), bool)
    eye[np.arange(width), V, np.arange(width)] = True
    eye[np.arange(width), G, np.arange(width)] = True
    n_const = len(closed.jaxpr.invars) - 1
    out = analysis.run(closed.jaxpr, closed.consts, [_Info(eye, None)] + [_Info(None, None)] * n_const)[0]
    m = int(np.prod(closed.jaxpr.outvars[0].aval.shape, dtype=int))
    deps = analysis.full(out, (m,))
    return Pattern(deps[:, G].copy(), deps[:, N].copy(), frozenset(analysis.dense))


def _concrete(value: Any) -> np.ndarray | None:
    try:
        return np.asarray(value)
    except Exception:  # keys, tokens: not foldable
        return None


def _shape(aval: Any) -> tuple[int, ...]:
    return tuple(getattr(aval, "shape", ()))


def _inexact(aval: Any) -> bool:
    dtype = getattr(aval, "dtype", None)
    return dtype is not None and bool(jnp.issubdtype(dtype, jnp.inexact))


def _sub(j: Any) -> tuple[Any, Sequence[Any]]:
    """``(jaxpr, consts)`` of a ClosedJaxpr or an open Jaxpr."""
    if isinstance(j, jcore.ClosedJaxpr):
        return j.jaxpr, j.consts
    return j, ()


class _Analysis:
    """The interpreter (module docstring). ``dense`` collects the primitives it did not know."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.dense: set[str] = set()
        #: Data movements whose indices were not known (each output element took every input element).
        self.index_misses = 0

    # -- helpers -------------------------------------------------------------
    def full(self, info: _Info, shape: tuple[int, ...]) -> np.ndarray:
        """``info.deps`` broadcast to ``[*shape, 3, width]`` (zeros for ``None``)."""
        if info.deps is None:
            return np.zeros((*shape, 3, self.width), bool)
        return np.broadcast_to(info.deps, (*shape, 3, self.width))

    def total(self, infos: Sequence[_Info]) -> np.ndarray:
        """``[3, width]``: the union of every element of ``infos``."""
        out = np.zeros((3, self.width), bool)
        for info in infos:
            if info.deps is not None:
                out |= info.deps.reshape(-1, 3, self.width).any(axis=0)
        return out

    @staticmethod
    def union(a: _Info, b: _Info) -> _Info:
        if a.deps is None and b.deps is None:
            same = a.known is not None and b.known is not None and np.array_equal(a.known, b.known)
            return _Info(None, a.known if same else None)
        if a.deps is None or b.deps is None:
            d = a.deps if b.deps is None else b.deps
            return _Info(np.array(d), None)
        return _Info(a.deps | b.deps, None)

    @staticmethod
    def same(a: Sequence[_Info], b: Sequence[_Info]) -> bool:
        for x, y in zip(a, b, strict=True):
            if (x.deps is None) != (y.deps is None):
                return False
            if x.deps is not None and not np.array_equal(x.deps, y.deps):
                return False
        return True

    # -- the walk ------------------------------------------------------------
    def run(self, jaxpr: Any, consts: Sequence[Any], args: Sequence[_Info]) -> list[_Info]:
        env: dict[Any, _Info] = {}

        def read(v: Any) -> _Info:
            if isinstance(v, jcore.Literal):
                return _Info(None, _concrete(v.val))
            return env[v]

        for v, c in zip(jaxpr.constvars, consts, strict=True):
            env[v] = _Info(None, _concrete(c))
        for v, a in zip(jaxpr.invars, args, strict=True):
            env[v] = a
        for eqn in jaxpr.eqns:
            outs = self.equation(eqn, [read(v) for v in eqn.invars])
            for v, o in zip(eqn.outvars, outs, strict=True):
                if not isinstance(v, jcore.DropVar):
                    env[v] = o
        return [read(v) for v in jaxpr.outvars]

    def equation(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        name = eqn.primitive.name
        avals = [v.aval for v in eqn.outvars]
        rule = _CALLS.get(name)
        if all(i.deps is None for i in ins):
            known = self.fold(eqn, ins, avals)
            if rule is None or any(k is not None for k in known):
                return [_Info(None, k) for k in known]
            # a sub-program with some inputs unknown: it may still know some outputs
        if rule is None:
            rule = _RULES.get(name)
        if rule is None:
            self.dense.add(name)
            outs = self.dense_rule(eqn, ins)
        else:
            outs = rule(self, eqn, ins)
        fixed = []
        for o, aval in zip(outs, avals, strict=True):
            d = o.deps
            if d is not None and not _inexact(aval):  # no derivative through an integer or a boolean
                d = np.array(d)
                d[..., G:, :] = False
            if d is not None and not d.any():
                d = None
            fixed.append(_Info(d, o.known if d is None else None))
        return fixed

    def fold(self, eqn: Any, ins: list[_Info], avals: list[Any]) -> list[np.ndarray | None]:
        """The outputs' values when every input is known (else ``None``)."""
        none = [None] * len(avals)
        if any(i.known is None for i in ins) or eqn.effects:
            return none
        if sum(int(np.prod(_shape(a), dtype=int)) for a in avals) > FOLD_LIMIT:
            return none
        values = [i.known for i in ins]
        quick = _NUMPY_FOLDS.get(eqn.primitive.name)
        if quick is not None and len(avals) == 1:
            out = quick(eqn.params, avals[0], *values)
            if out is not None:
                return [np.asarray(out, dtype=avals[0].dtype)]
        try:
            out = eqn.primitive.bind(*values, **eqn.params)
        except Exception:  # a primitive that cannot run here: its value stays unknown
            return none
        outs = out if eqn.primitive.multiple_results else [out]
        return [_concrete(o) for o in outs]

    # -- rules ---------------------------------------------------------------
    def dense_rule(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        """Every output element depends on every input element, non-affinely."""
        t = self.total(ins)
        t[N] = t[G]
        return [_Info(np.broadcast_to(t, (*_shape(v.aval), 3, self.width)).copy(), None) for v in eqn.outvars]

    def elementwise(self, eqn: Any, ins: list[_Info], kind: str) -> list[_Info]:
        shape = _shape(eqn.outvars[0].aval)
        out = np.zeros((*shape, 3, self.width), bool)
        for i in ins:
            if i.deps is not None:
                out |= self.full(i, shape)
        if kind == "nonlinear":
            out[..., N, :] = out[..., G, :]
        elif kind == "constant":
            out[..., G:, :] = False
        return [_Info(out, None)]

    def product(self, eqn: Any, ins: list[_Info], divide: bool) -> list[_Info]:
        """``a * b``: the derivative ``a' b + a b'`` varies in ``a``'s ``G``
        where ``b``'s value depends on ``z`` (and the other way round); for
        ``a / b``, in ``a``'s ``G`` where ``b``'s value does, and in all of
        ``b``'s ``G``. Zero where a known factor (the numerator) is."""
        shape = _shape(eqn.outvars[0].aval)
        a, b = (self.full(i, shape) for i in ins)
        out = a | b
        ga, gb = a[..., G, :], b[..., G, :]
        va, vb = a[..., V, :].any(-1), b[..., V, :].any(-1)
        out[..., N, :] |= ga & vb[..., None]
        out[..., N, :] |= gb if divide else gb & va[..., None]
        for i in ins[:1] if divide else ins:
            if i.known is not None:
                out &= np.broadcast_to(i.known != 0, shape)[..., None, None]
        return [_Info(out, None)]

    def select(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        shape = _shape(eqn.outvars[0].aval)
        pred, cases = ins[0], ins[1:]
        if pred.deps is None and pred.known is not None:  # a known choice: exact
            which = np.broadcast_to(pred.known.astype(int), shape)
            stack = np.stack([self.full(c, shape) for c in cases])
            return [_Info(np.take_along_axis(stack, which[None, ..., None, None], axis=0)[0], None)]
        out = np.zeros((*shape, 3, self.width), bool)
        for c in cases:
            out |= self.full(c, shape)
        if pred.deps is not None:
            p = self.full(pred, shape)[..., V, :]
            if all(c.deps is None and c.known is not None for c in cases):  # constant where all cases agree
                first = np.broadcast_to(cases[0].known, shape)
                differ = np.zeros(shape, bool)
                for c in cases[1:]:
                    differ |= np.broadcast_to(c.known, shape) != first
                p = p & differ[..., None]
            out[..., V, :] |= p
            jumps = p.any(-1)
            out[..., N, :] |= out[..., G, :] & jumps[..., None]
        return [_Info(out, None)]

    def batched(self, eqn: Any, ins: list[_Info], data: Sequence[int], params: Mapping[str, Any] | None = None,
                ) -> list[np.ndarray]:
        """The primitive applied to the channels of the ``data`` operands (as
        0/1 floats, vmapped over channels and columns), the other operands at
        their known values: what each output element moves or sums from."""
        k = 3 * self.width
        args, axes = [], []
        for j, (info, var) in enumerate(zip(ins, eqn.invars, strict=True)):
            if j in data:
                shape = _shape(var.aval)
                d = self.full(info, shape).reshape(*shape, k)
                args.append(np.moveaxis(d, -1, 0).astype(np.float64))
                axes.append(0)
            else:
                args.append(info.known)
                axes.append(None)
        prim, kw = eqn.primitive, dict(eqn.params if params is None else params)
        out = jax.vmap(lambda *a: prim.bind(*a, **kw), in_axes=axes)(*args)
        outs = out if prim.multiple_results else [out]
        result = []
        for o in outs:
            o = np.asarray(o)
            result.append(np.moveaxis(o > 0, 0, -1).reshape(*o.shape[1:], 3, self.width))
        return result

    def move(self, eqn: Any, ins: list[_Info], data: Sequence[int], kind: str = "linear") -> list[_Info]:
        """A data-movement or summing primitive: exact when its other operands
        (indices, a condition) are known; otherwise each output element
        depends on every element of the data operands (and its derivative
        jumps where a non-constant index changes)."""
        others = [j for j in range(len(ins)) if j not in data]
        if all(ins[j].known is not None and ins[j].deps is None for j in others):
            try:
                outs = self.batched(eqn, ins, data)
            except Exception:  # e.g. a dtype-specific parameter: treat densely
                self.dense.add(eqn.primitive.name)
                return self.dense_rule(eqn, ins)
            if kind == "nonlinear":
                for o in outs:
                    o[..., N, :] = o[..., G, :]
            return [_Info(o, None) for o in outs]
        self.index_misses += 1
        t = self.total([ins[j] for j in data])
        index = self.total([ins[j] for j in others])
        t[V] |= index[V]
        if index[V].any() or kind == "nonlinear":
            t[N] = t[G]
        return [_Info(np.broadcast_to(t, (*_shape(v.aval), 3, self.width)).copy(), None) for v in eqn.outvars]

    def dot(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        """``dot_general``: each term ``a_ik b_kj`` brings ``a_ik``'s sets if
        ``b_kj`` can be non-zero, ``b_kj``'s if ``a_ik`` can, and (a product)
        ``a_ik``'s ``G`` to ``N`` if ``b_kj``'s value depends on ``z``, and the
        other way round."""
        a, b = ins
        shapes = [_shape(v.aval) for v in eqn.invars]
        dims = eqn.params["dimension_numbers"]

        def nonzero(i: _Info, shape: tuple[int, ...]) -> np.ndarray:
            if i.deps is None and i.known is not None:
                return np.broadcast_to(i.known != 0, shape).astype(np.float64)
            return np.ones(shape)

        def channels(i: _Info, shape: tuple[int, ...]) -> np.ndarray:
            return np.moveaxis(self.full(i, shape).reshape(*shape, 3 * self.width), -1, 0).astype(np.float64)

        def left(x: np.ndarray, y: np.ndarray) -> np.ndarray:  # x with a leading batch axis
            return _dot_general(x, y, dims, 0)

        def right(x: np.ndarray, y: np.ndarray) -> np.ndarray:  # y with a leading batch axis
            return _dot_general(x, y, dims, 1)

        out_shape = _shape(eqn.outvars[0].aval)
        total = np.zeros((3 * self.width, *out_shape))
        if a.deps is not None:
            total += left(channels(a, shapes[0]), nonzero(b, shapes[1]))
        if b.deps is not None:
            total += right(nonzero(a, shapes[0]), channels(b, shapes[1]))
        out = np.moveaxis(total > 0, 0, -1).reshape(*out_shape, 3, self.width)
        if a.deps is not None and b.deps is not None:
            fa, fb = self.full(a, shapes[0]), self.full(b, shapes[1])
            has_a, has_b = fa[..., V, :].any(-1).astype(float), fb[..., V, :].any(-1).astype(float)
            ga = np.moveaxis(fa[..., G, :], -1, 0).astype(float)
            gb = np.moveaxis(fb[..., G, :], -1, 0).astype(float)
            cross = left(ga, has_b) + right(has_a, gb)  # [width, *out]
            out[..., N, :] |= np.moveaxis(cross > 0, 0, -1)
        return [_Info(out, None)]

    # -- sub-programs ----------------------------------------------------------
    def call(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        params = eqn.params
        j = params.get("jaxpr", params.get("call_jaxpr"))
        jaxpr, consts = _sub(j)
        return self.run(jaxpr, consts, ins)

    def custom(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        """A custom derivative rule: the value from the primal program; the
        derivative taken as non-zero, and varying, wherever the value depends
        on a column through an input's derivative."""
        params = eqn.params
        jaxpr, consts = _sub(params.get("call_jaxpr", params.get("fun_jaxpr")))
        outs = self.run(jaxpr, consts, ins)
        if all(i.deps is None for i in ins):
            return outs
        through = [_Info(None if i.deps is None else np.repeat(i.deps[..., G:G + 1, :], 3, axis=-2), i.known)
                   for i in ins]
        derivative = self.run(jaxpr, consts, through)
        result = []
        for o, d, var in zip(outs, derivative, eqn.outvars, strict=True):
            shape = _shape(var.aval)
            value = self.full(o, shape).copy()
            g = self.full(d, shape)[..., V, :]
            value[..., G, :] = g
            value[..., N, :] = g
            result.append(_Info(value, None))
        return result

    def cond(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        branches = eqn.params["branches"]
        index, ops = ins[0], ins[1:]
        if index.deps is None and index.known is not None:
            jaxpr, consts = _sub(branches[int(np.clip(index.known, 0, len(branches) - 1))])
            return self.run(jaxpr, consts, ops)
        merged: list[_Info] | None = None
        for branch in branches:
            jaxpr, consts = _sub(branch)
            outs = self.run(jaxpr, consts, ops)
            merged = outs if merged is None else [self.union(a, b) for a, b in zip(merged, outs, strict=True)]
        assert merged is not None
        if index.deps is not None:
            p = index.deps[V]
            result = []
            for o, var in zip(merged, eqn.outvars, strict=True):
                d = self.full(o, _shape(var.aval)).copy()
                d[..., V, :] |= p
                d[..., N, :] |= d[..., G, :]
                result.append(_Info(d, None))
            return result
        return merged

    def scan(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        p = eqn.params
        jaxpr, consts = _sub(p["jaxpr"])
        nc, nk, length = p["num_consts"], p["num_carry"], p["length"]
        fixed, carry, xs = ins[:nc], list(ins[nc:nc + nk]), ins[nc + nk:]
        y_vars = eqn.outvars[nk:]
        misses = self.index_misses
        looped = self.scan_fixpoint(jaxpr, consts, fixed, carry, xs, nk, y_vars)
        if self.index_misses == misses or length * max(1, len(jaxpr.eqns)) > UNROLL_BUDGET:
            return looped
        self.index_misses = misses  # unrolled, the loop counter and the xs are known at each step
        ys: list[list[_Info]] = []
        steps = range(length - 1, -1, -1) if p["reverse"] else range(length)
        for t in steps:
            x_t = [_Info(None if x.deps is None else x.deps[t], None if x.known is None else x.known[t])
                   for x in xs]
            out = self.run(jaxpr, consts, [*fixed, *carry, *x_t])
            carry, y = out[:nk], out[nk:]
            ys.append(y)
        if p["reverse"]:
            ys.reverse()
        stacked = []
        for j, var in enumerate(y_vars):
            per = [y[j] for y in ys]
            if all(y.deps is None for y in per):
                known = None if any(y.known is None for y in per) else np.stack([y.known for y in per])
                stacked.append(_Info(None, known))
            else:
                shape = _shape(var.aval)[1:]
                stacked.append(_Info(np.stack([self.full(y, shape) for y in per]), None))
        return [*carry, *stacked]

    def scan_fixpoint(self, jaxpr: Any, consts: Sequence[Any], fixed: list[_Info], carry: list[_Info],
                      xs: list[_Info], nk: int, y_vars: Sequence[Any]) -> list[_Info]:
        """A scan's outputs for any trip count: the carry's sets grown to a fixed
        point, each ``xs`` slice the union of all, each ``ys`` slice the same."""
        x_any = [_Info(None if x.deps is None else x.deps.any(axis=0), None) for x in xs]
        carry = [_Info(c.deps, None) for c in carry]
        while True:
            out = self.run(jaxpr, consts, [*fixed, *carry, *x_any])
            new = [self.union(c, o) for c, o in zip(carry, out[:nk], strict=True)]
            new = [_Info(c.deps, None) for c in new]
            if self.same(new, carry):
                break
            carry = new
        ys = []
        for y, var in zip(out[nk:], y_vars, strict=True):
            ys.append(_Info(None if y.deps is None else
                            np.broadcast_to(y.deps, (*_shape(var.aval)[:1], *y.deps.shape)).copy(), None))
        return [*carry, *ys]

    def while_loop(self, eqn: Any, ins: list[_Info]) -> list[_Info]:
        p = eqn.params
        cj, cc = _sub(p["cond_jaxpr"])
        bj, bc = _sub(p["body_jaxpr"])
        cn, bn = p["cond_nconsts"], p["body_nconsts"]
        c_fixed, b_fixed, carry = ins[:cn], ins[cn:cn + bn], list(ins[cn + bn:])
        budget = UNROLL_BUDGET
        while budget > 0:  # exact while the condition is known
            pred = self.run(cj, cc, [*c_fixed, *carry])[0]
            if pred.deps is not None or pred.known is None:
                break
            if not bool(pred.known):
                return carry
            carry = self.run(bj, bc, [*b_fixed, *carry])
            budget -= max(1, len(bj.eqns))
        carry = [_Info(c.deps, None) for c in carry]
        while True:
            pred = self.run(cj, cc, [*c_fixed, *carry])[0]
            out = self.run(bj, bc, [*b_fixed, *carry])
            new = []
            for c, o, var in zip(carry, out, eqn.outvars, strict=True):
                u = self.union(c, o)
                if pred.deps is not None:  # the trip count depends on z
                    d = self.full(u, _shape(var.aval)).copy()
                    d[..., V, :] |= pred.deps[V]
                    d[..., N, :] |= d[..., G, :]
                    u = _Info(d, None)
                new.append(_Info(u.deps, None))
            if self.same(new, carry):
                return carry
            carry = new


_LINEAR = ("add", "sub", "neg", "add_any", "convert_element_type", "copy", "copy_p", "reduce_precision", "real",
           "imag", "conj", "complex", "pvary", "sharding_constraint", "mesh_cast")
_NONLINEAR = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
              "exp", "exp2", "log", "log1p", "expm1", "logistic", "sqrt", "rsqrt", "cbrt", "pow", "atan2", "abs",
              "max", "min", "erf", "erfc", "erf_inv", "lgamma", "digamma", "igamma", "igammac", "square", "rem",
              "clamp", "polygamma", "zeta", "bessel_i0e", "bessel_i1e", "regularized_incomplete_beta",
              "random_gamma_grad", "igamma_grad_a")
_CONSTANT = ("sign", "floor", "ceil", "round", "is_finite", "eq", "ne", "lt", "le", "gt", "ge", "and", "or", "not",
             "xor", "stop_gradient", "population_count", "clz", "shift_left", "shift_right_logical",
             "shift_right_arithmetic", "nextafter")


def _dot_general(x: np.ndarray, y: np.ndarray, dims: Any, lead: int) -> np.ndarray:
    """``lax.dot_general(x, y, dims)`` in NumPy, with a leading batch axis on
    ``x`` (``lead`` 0) or ``y`` (1) carried to the front of the result."""
    (xc, yc), (xb, yb) = dims
    rank_x, rank_y = x.ndim - (lead == 0), y.ndim - (lead == 1)
    letters = iter("abcdefghijklmnopqrstuvwxy")
    xs = [next(letters) for _ in range(rank_x)]
    shared = dict(zip(yc, (xs[i] for i in xc), strict=True)) | dict(zip(yb, (xs[i] for i in xb), strict=True))
    ys = [shared[j] if j in shared else next(letters) for j in range(rank_y)]
    out = [xs[i] for i in xb] + [xs[i] for i in range(rank_x) if i not in xc and i not in xb]
    out += [ys[j] for j in range(rank_y) if j not in yc and j not in yb]
    sx = ("z" if lead == 0 else "") + "".join(xs)
    sy = ("z" if lead == 1 else "") + "".join(ys)
    return np.einsum(f"{sx},{sy}->z{''.join(out)}", x, y)


def _reshape(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    if eqn.params.get("dimensions") is not None:
        return a.move(eqn, ins, [0])
    shape = _shape(eqn.outvars[0].aval)
    return [_Info(a.full(ins[0], _shape(eqn.invars[0].aval)).reshape(*shape, 3, a.width), None)]


def _broadcast(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    if len(ins) > 1:
        return a.move(eqn, ins, [0])
    shape = _shape(eqn.outvars[0].aval)
    view = [1] * len(shape)
    for i, dim in enumerate(eqn.params["broadcast_dimensions"]):
        view[dim] = _shape(eqn.invars[0].aval)[i]
    d = a.full(ins[0], _shape(eqn.invars[0].aval)).reshape(*view, 3, a.width)
    return [_Info(np.broadcast_to(d, (*shape, 3, a.width)).copy(), None)]


def _slice(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    p = eqn.params
    strides = p["strides"] or (1,) * len(p["start_indices"])
    index = tuple(slice(s, e, st) for s, e, st in zip(p["start_indices"], p["limit_indices"], strides, strict=True))
    return [_Info(a.full(ins[0], _shape(eqn.invars[0].aval))[index].copy(), None)]


def _squeeze(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    shape = _shape(eqn.outvars[0].aval)
    return [_Info(a.full(ins[0], _shape(eqn.invars[0].aval)).reshape(*shape, 3, a.width), None)]


def _transpose(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    perm = tuple(eqn.params["permutation"])
    r = len(perm)
    return [_Info(np.transpose(a.full(ins[0], _shape(eqn.invars[0].aval)), (*perm, r, r + 1)).copy(), None)]


def _concatenate(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    parts = [a.full(i, _shape(v.aval)) for i, v in zip(ins, eqn.invars, strict=True)]
    return [_Info(np.concatenate(parts, axis=eqn.params["dimension"]), None)]


def _reduce(kind: str) -> Callable[[_Analysis, Any, list[_Info]], list[_Info]]:
    def rule(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
        axes = tuple(eqn.params["axes"])
        d = a.full(ins[0], _shape(eqn.invars[0].aval)).any(axis=axes)
        if kind == "nonlinear":
            d[..., N, :] = d[..., G, :]
        return [_Info(d, None)]

    return rule


def _cumulative(kind: str) -> Callable[[_Analysis, Any, list[_Info]], list[_Info]]:
    def rule(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
        axis, reverse = eqn.params["axis"], eqn.params["reverse"]
        d = a.full(ins[0], _shape(eqn.invars[0].aval))
        d = np.flip(np.logical_or.accumulate(np.flip(d, axis), axis=axis), axis) if reverse else \
            np.logical_or.accumulate(d, axis=axis)
        if kind == "nonlinear":
            d[..., N, :] = d[..., G, :]
        return [_Info(d, None)]

    return rule


def _sort(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    axis = eqn.params["dimension"]
    along = None
    for i, v in zip(ins, eqn.invars, strict=True):
        d = a.full(i, _shape(v.aval)).any(axis=axis, keepdims=True)
        along = d if along is None else along | d
    assert along is not None
    along = np.array(along)
    along[..., N, :] = along[..., G, :]
    return [_Info(np.broadcast_to(along, (*_shape(v.aval), 3, a.width)).copy(), None) for v in eqn.outvars]


def _integer_pow(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    y = eqn.params["y"]
    if y == 0:
        return [_Info(None, None)]
    return a.elementwise(eqn, ins, "linear" if y == 1 else "nonlinear")


def _split(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    d = a.full(ins[0], _shape(eqn.invars[0].aval))
    cuts = np.cumsum(eqn.params["sizes"])[:-1]
    return [_Info(part.copy(), None) for part in np.split(d, cuts, axis=eqn.params["axis"])]


def _identity_multi(a: _Analysis, eqn: Any, ins: list[_Info]) -> list[_Info]:
    return list(ins)


def _np_broadcast(params: Mapping[str, Any], aval: Any, x: np.ndarray) -> np.ndarray:
    view = [1] * len(aval.shape)
    for i, dim in enumerate(params["broadcast_dimensions"]):
        view[dim] = x.shape[i]
    return np.broadcast_to(x.reshape(view), aval.shape)


def _np_iota(params: Mapping[str, Any], aval: Any) -> np.ndarray:
    shape, dim = tuple(params["shape"]), params["dimension"]
    view = [1] * len(shape)
    view[dim] = shape[dim]
    return np.broadcast_to(np.arange(shape[dim]).reshape(view), shape)


def _np_float(fn: Callable[..., np.ndarray]) -> Callable[..., np.ndarray | None]:
    """``fn`` for floating-point values only (integer division and overflow are XLA's)."""
    def run(params: Mapping[str, Any], aval: Any, *xs: np.ndarray) -> np.ndarray | None:
        if not all(np.issubdtype(x.dtype, np.floating) for x in xs):
            return None
        with np.errstate(all="ignore"):
            return fn(*xs)

    return run


#: Folds done in NumPy (no XLA compile per shape); the rest by ``primitive.bind``.
_NUMPY_FOLDS: dict[str, Callable[..., np.ndarray | None]] = {
    "broadcast_in_dim": lambda p, aval, x, *dyn: None if dyn else _np_broadcast(p, aval, x),
    "convert_element_type": lambda p, aval, x: x.astype(aval.dtype),
    "iota": lambda p, aval: _np_iota(p, aval),
    "reshape": lambda p, aval, x, *dyn: None if dyn or p.get("dimensions") is not None else x.reshape(aval.shape),
    "squeeze": lambda p, aval, x: x.reshape(aval.shape),
    "transpose": lambda p, aval, x: np.transpose(x, p["permutation"]),
    "select_n": lambda p, aval, pred, *cases: np.choose(np.broadcast_to(pred.astype(int), aval.shape),
                                                        [np.broadcast_to(c, aval.shape) for c in cases]),
    "concatenate": lambda p, aval, *xs: np.concatenate(xs, axis=p["dimension"]),
    "add": _np_float(np.add),
    "sub": _np_float(np.subtract),
    "mul": _np_float(np.multiply),
    "div": _np_float(np.divide),
    "neg": _np_float(np.negative),
    "integer_pow": lambda p, aval, x: _np_float(lambda v: v ** p["y"])(p, aval, x),
    "lt": lambda p, aval, a, b: np.less(a, b),
    "le": lambda p, aval, a, b: np.less_equal(a, b),
    "gt": lambda p, aval, a, b: np.greater(a, b),
    "ge": lambda p, aval, a, b: np.greater_equal(a, b),
    "eq": lambda p, aval, a, b: np.equal(a, b),
    "ne": lambda p, aval, a, b: np.not_equal(a, b),
}

_Rule = Callable[[_Analysis, Any, list[_Info]], list[_Info]]
_RULES: dict[str, _Rule] = {}
for _name in _LINEAR:
    _RULES[_name] = lambda a, e, i: a.elementwise(e, i, "linear")
for _name in _NONLINEAR:
    _RULES[_name] = lambda a, e, i: a.elementwise(e, i, "nonlinear")
for _name in _CONSTANT:
    _RULES[_name] = lambda a, e, i: a.elementwise(e, i, "constant")
_RULES.update({
    "optimization_barrier": _identity_multi,
    "mul": lambda a, e, i: a.product(e, i, divide=False),
    "div": lambda a, e, i: a.product(e, i, divide=True),
    "integer_pow": _integer_pow,
    "select_n": _Analysis.select,
    "reshape": _reshape,
    "broadcast_in_dim": _broadcast,
    "slice": _slice,
    "squeeze": _squeeze,
    "transpose": _transpose,
    "concatenate": _concatenate,
    "stack": lambda a, e, i: [_Info(np.stack([a.full(x, _shape(v.aval)) for x, v in zip(i, e.invars, strict=True)],
                                             axis=e.params["axis"]), None)],
    "split": _split,
    "rev": lambda a, e, i: a.move(e, i, [0]),
    "pad": lambda a, e, i: a.move(e, i, [0, 1]),
    "gather": lambda a, e, i: a.move(e, i, [0]),
    "dynamic_slice": lambda a, e, i: a.move(e, i, [0]),
    "dynamic_update_slice": lambda a, e, i: a.move(e, i, [0, 1]),
    "scatter": lambda a, e, i: a.move(e, i, [0, 2]),
    "scatter-add": lambda a, e, i: a.move(e, i, [0, 2]),
    "scatter_add": lambda a, e, i: a.move(e, i, [0, 2]),
    "scatter-sub": lambda a, e, i: a.move(e, i, [0, 2]),
    "scatter_sub": lambda a, e, i: a.move(e, i, [0, 2]),
    "scatter-mul": lambda a, e, i: a.move(e, i, [0, 2], "nonlinear"),
    "scatter_mul": lambda a, e, i: a.move(e, i, [0, 2], "nonlinear"),
    "scatter-min": lambda a, e, i: a.move(e, i, [0, 2], "nonlinear"),
    "scatter_min": lambda a, e, i: a.move(e, i, [0, 2], "nonlinear"),
    "scatter-max": lambda a, e, i: a.move(e, i, [0, 2], "nonlinear"),
    "scatter_max": lambda a, e, i: a.move(e, i, [0, 2], "nonlinear"),
    "reduce_sum": _reduce("linear"),
    "reduce_max": _reduce("nonlinear"),
    "reduce_min": _reduce("nonlinear"),
    "reduce_prod": _reduce("nonlinear"),
    "reduce_and": _reduce("linear"),
    "reduce_or": _reduce("linear"),
    "reduce_xor": _reduce("linear"),
    "argmax": _reduce("linear"),
    "argmin": _reduce("linear"),
    "cumsum": _cumulative("linear"),
    "cumprod": _cumulative("nonlinear"),
    "cummax": _cumulative("nonlinear"),
    "cummin": _cumulative("nonlinear"),
    "cumlogsumexp": _cumulative("nonlinear"),
    "sort": _sort,
    "dot_general": _Analysis.dot,
})
_CALLS: dict[str, _Rule] = {
    "jit": _Analysis.call,
    "pjit": _Analysis.call,
    "closed_call": _Analysis.call,
    "core_call": _Analysis.call,
    "remat2": _Analysis.call,
    "checkpoint": _Analysis.call,
    "custom_jvp_call": _Analysis.custom,
    "custom_vjp_call": _Analysis.custom,
    "custom_vjp_call_jaxpr": _Analysis.custom,
    "cond": _Analysis.cond,
    "scan": _Analysis.scan,
    "while": _Analysis.while_loop,
}
