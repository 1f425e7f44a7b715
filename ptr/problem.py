"""Problem definition: what a plugin declares, and nothing about how it is solved.

A :class:`Problem` is a free- or fixed-final-time optimal control problem on a
node mesh of ``N`` intervals (``N + 1`` nodes):

    minimize    J_convex(X, U, s, p) + sum_k phi(x_k, u_k, p)
    subject to  x' = f(x, u, p, c)             (dynamics, first-order-hold u)
                s_k = t_{k+1} - t_k             (time dilation, paper eq. 22)
                x_min <= x_k <= x_max, u_min <= u_k <= u_max, ...
                convex constraints on (X, U, s, p)
                g(x_k, u_k, p, c) <= 0, h(x_k, u_k, p, c) = 0  at chosen nodes

``f``, ``g``, ``h`` and ``phi`` are written in ``jax.numpy``; the core derives
every Jacobian. ``c`` is a mapping of *runtime constants* (named arrays whose
values may change between solves without recompiling anything, e.g. a boundary
state); the convex part sees the same constants as CVXPY parameters.

Shapes: ``X[N+1, nx]``, ``U[N+1, nu]``, ``s[N]``, ``p[np]``.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

Array = Any  # a numpy or jax array
ConstFn = Callable[..., Array]


class TimeMode(enum.Enum):
    """How the time mesh is decided.

    FIXED: the final time ``final_time`` is given and the mesh is uniform,
        ``s_k = final_time / N``.
    FREE_PER_INTERVAL: one dilation ``s_k`` per interval, each a decision
        variable within ``s_bounds`` (the paper's adaptive mesh, eq. 22).
    FREE_SHARED: one dilation shared by all intervals (uniform mesh, free
        final time ``N * s``).
    """

    FIXED = "fixed"
    FREE_PER_INTERVAL = "free_per_interval"
    FREE_SHARED = "free_shared"


class ConstraintKind(enum.Enum):
    """``INEQUALITY``: ``g(...) <= 0``. ``EQUALITY``: ``h(...) = 0``."""

    INEQUALITY = "inequality"
    EQUALITY = "equality"


def _as_nodes(nodes: Sequence[int] | slice | None, n_nodes: int) -> np.ndarray:
    if nodes is None:
        return np.arange(n_nodes)
    if isinstance(nodes, slice):
        return np.arange(n_nodes)[nodes]
    idx = np.asarray(nodes, dtype=int).reshape(-1)
    idx = np.where(idx < 0, idx + n_nodes, idx)
    return idx


@dataclass(frozen=True, kw_only=True)
class NonconvexConstraint:
    """A non-convex constraint ``fn(x_k, u_k, p, c) <= 0`` (or ``== 0``).

    It is linearized about the reference at every PTR iteration and relaxed by a
    non-negative virtual buffer with an exact l1 penalty.

    Attributes:
        fn: ``(x[nx], u[nu], p[np], c) -> value[m]`` in jax.numpy (a scalar is
            taken as ``m = 1``).
        nodes: node indices where it holds (``None`` = every node; negative
            indices count from the end, so ``[-1]`` is the final node).
        kind: inequality or equality.
        scale: divides ``fn`` inside the subproblem so its buffer is O(1).
        name: used in logs and violation reports.
        between_nodes: also impose it at this many evenly spaced instants
            inside every interval whose two end nodes are in ``nodes``
            (``tau = i / (between_nodes + 1)``), on the state integrated from
            the interval's first node under the first-order-hold input: the
            constraint then holds between the nodes too, not only at them.
        at_nodes: impose it at the nodes themselves (``False`` for a
            constraint that the node bounds already cover).
        per_interval: ``fn`` is then ``(x_k, u_k, u_{k+1}, s_k, p, c)``: a
            function of an interval's first node, both its inputs and its
            duration, imposed once on every interval whose two end nodes are
            in ``nodes`` (e.g. a Bernstein coefficient of a polynomial state,
            which bounds it over the whole interval); ``between_nodes`` and
            ``at_nodes`` do not apply. Several such constraints that run one
            function on their own data (one per cluster, say) can give a
            :class:`ptr.SharedKernel` as ``fn``: the solver then traces that
            function once for all of them, not once each.
    """

    fn: ConstFn
    name: str
    nodes: Sequence[int] | slice | None = None
    kind: ConstraintKind = ConstraintKind.INEQUALITY
    scale: float = 1.0
    between_nodes: int = 0
    at_nodes: bool = True
    per_interval: bool = False

    @property
    def on_nodes(self) -> bool:
        """Imposed at the nodes themselves."""
        return self.at_nodes and not self.per_interval

    @property
    def on_intervals(self) -> int:
        """Rows per interval and output: ``between_nodes``, or 1 for a
        ``per_interval`` constraint."""
        return 1 if self.per_interval else self.between_nodes


@dataclass(frozen=True, kw_only=True)
class NonconvexCost:
    """A non-convex cost term ``sum_{k in nodes} fn(x_k, u_k, p, c)``, linearized
    about the reference at every iteration (the trust region bounds the step)."""

    fn: ConstFn
    name: str
    nodes: Sequence[int] | slice | None = None


class Variables(NamedTuple):
    """The subproblem's decision variables in physical (unscaled) units, as
    CVXPY expressions, handed to a plugin's convex cost and constraints.

    Attributes:
        X: ``[N+1, nx]`` node states.
        U: ``[N+1, nu]`` node inputs (first-order hold between nodes).
        s: ``[N]`` interval durations ``s_k = t_{k+1} - t_k`` (eq. 22).
        p: ``[np]`` static parameters (a zero-size constant when ``np = 0``).
        tf: total duration ``sum(s)`` (final time minus initial time).
        c: runtime constants as CVXPY Parameters, by name.
        extra: plugin-declared extra convex variables, by name.
        ref: the reference trajectory of the iteration as CVXPY Parameters
            (a :class:`Guess` of ``X, U, s, p`` in physical units). A convex
            term in ``v.X - v.ref.X`` that vanishes at the reference (for
            example the curvature a linearized cost loses) changes the steps
            but not the converged solution.
    """

    X: Any
    U: Any
    s: Any
    p: Any
    tf: Any
    c: Mapping[str, Any]
    extra: Mapping[str, Any]
    ref: Any = None


class Guess(NamedTuple):
    """A reference trajectory: ``X[N+1, nx]``, ``U[N+1, nu]``, ``s[N]``, ``p[np]``."""

    X: np.ndarray
    U: np.ndarray
    s: np.ndarray
    p: np.ndarray


@dataclass(frozen=True, kw_only=True)
class Scaling:
    """Affine scaling hints ``z = scale * z_hat + center``, per component.

    Any field left ``None`` is derived: from finite bounds when there are
    (``center`` = midpoint, ``scale`` = half-width), else from the initial
    guess's range (at least 1).
    """

    x_scale: Array | None = None
    x_center: Array | None = None
    u_scale: Array | None = None
    u_center: Array | None = None
    s_scale: float | None = None
    s_center: float | None = None
    p_scale: Array | None = None
    p_center: Array | None = None


ConvexCostFn = Callable[[Variables], Any]
ConvexConstraintsFn = Callable[[Variables], list]
GuessFn = Callable[[Mapping[str, np.ndarray]], Guess]


@dataclass(frozen=True, kw_only=True)
class Problem:
    """A complete optimal control problem, as a plugin declares it.

    Attributes:
        name: the problem's name (for logs and the registry).
        nx, nu, n_params: state, input and static-parameter dimensions.
        N: number of intervals of the node mesh.
        dynamics: ``f(x[nx], u[nu], p[np], c) -> xdot[nx]`` in jax.numpy.
        time_mode: see :class:`TimeMode`.
        final_time: total duration for ``TimeMode.FIXED``.
        s_bounds: ``(s_min, s_max)`` bounds on each dilation (free modes).
        x_bounds, u_bounds, p_bounds: ``(lower, upper)``, each broadcastable to
            ``[nx]`` or ``[N+1, nx]`` (resp. ``nu``, ``np``); ``+-inf`` = none.
        initial_state, final_state: ``[nx]`` boundary values, ``nan`` = free.
        convex_cost: ``v -> scalar CVXPY expression`` (convex).
        convex_constraints: ``v -> list of CVXPY constraints`` (convex, DPP).
        nonconvex_constraints: linearized every iteration, with buffers.
        nonconvex_costs: linearized every iteration.
        constants: runtime constants, name -> default value (numpy array).
        extra_variables: name -> shape of extra convex decision variables
            (e.g. the UGV problem's gamma_e per target), seen in ``v.extra``.
        guess: ``constants -> Guess``, the initial reference.
        scaling: scaling hints.
        time_offset: the time of node 0 (default 0), for node times only.
    """

    name: str
    nx: int
    nu: int
    N: int
    dynamics: ConstFn
    guess: GuessFn
    n_params: int = 0
    time_mode: TimeMode = TimeMode.FIXED
    final_time: float | None = None
    s_bounds: tuple[float, float] | None = None
    x_bounds: tuple[Array, Array] | None = None
    u_bounds: tuple[Array, Array] | None = None
    p_bounds: tuple[Array, Array] | None = None
    initial_state: Array | None = None
    final_state: Array | None = None
    convex_cost: ConvexCostFn | None = None
    convex_constraints: ConvexConstraintsFn | None = None
    nonconvex_constraints: tuple[NonconvexConstraint, ...] = ()
    nonconvex_costs: tuple[NonconvexCost, ...] = ()
    constants: Mapping[str, Array] = field(default_factory=dict)
    extra_variables: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    scaling: Scaling = field(default_factory=Scaling)
    time_offset: float = 0.0

    def __post_init__(self) -> None:
        _check_positive_int("nx", self.nx)
        _check_positive_int("nu", self.nu)
        _check_positive_int("N", self.N)
        if not isinstance(self.n_params, int) or self.n_params < 0:
            raise ValueError(f"Problem {self.name!r}: n_params must be an int >= 0, got {self.n_params!r}")
        if not isinstance(self.time_mode, TimeMode):
            raise TypeError(f"Problem {self.name!r}: time_mode must be a TimeMode, got {self.time_mode!r}")
        if self.time_mode is TimeMode.FIXED:
            if self.final_time is None or not np.isfinite(self.final_time) or self.final_time <= 0:
                raise ValueError(
                    f"Problem {self.name!r}: time_mode FIXED needs final_time > 0, got {self.final_time!r}"
                )
        else:
            if self.s_bounds is None:
                raise ValueError(f"Problem {self.name!r}: time_mode {self.time_mode.name} needs s_bounds")
            lo, hi = self.s_bounds
            if not (0 <= lo < hi < np.inf):
                raise ValueError(
                    f"Problem {self.name!r}: s_bounds must satisfy 0 <= s_min < s_max < inf, got {self.s_bounds!r}"
                )
        for label, bounds, n in (
            ("x_bounds", self.x_bounds, self.nx),
            ("u_bounds", self.u_bounds, self.nu),
            ("p_bounds", self.p_bounds, self.n_params),
        ):
            if bounds is None:
                continue
            lo, hi = (np.asarray(b, dtype=float) for b in bounds)
            if lo.shape[-1:] not in ((n,), ()) or hi.shape[-1:] not in ((n,), ()):
                raise ValueError(
                    f"Problem {self.name!r}: {label} must broadcast to [{n}], got shapes {lo.shape}, {hi.shape}"
                )
            if np.any(lo > hi):
                raise ValueError(f"Problem {self.name!r}: {label} has lower > upper: {lo} > {hi}")
        for label, state in (("initial_state", self.initial_state), ("final_state", self.final_state)):
            if state is not None and np.asarray(state).shape != (self.nx,):
                raise ValueError(
                    f"Problem {self.name!r}: {label} must have shape ({self.nx},), got {np.asarray(state).shape}"
                )
        names = [c.name for c in self.nonconvex_constraints] + [c.name for c in self.nonconvex_costs]
        if len(set(names)) != len(names):
            raise ValueError(f"Problem {self.name!r}: non-convex constraint/cost names repeat: {names}")
        for con in self.nonconvex_constraints:
            if not isinstance(con.between_nodes, int) or con.between_nodes < 0:
                raise ValueError(
                    f"Problem {self.name!r}: constraint {con.name!r} needs between_nodes >= 0, "
                    f"got {con.between_nodes!r}"
                )
            if con.per_interval and con.between_nodes:
                raise ValueError(
                    f"Problem {self.name!r}: constraint {con.name!r} is per_interval: between_nodes does not apply"
                )
            if not con.at_nodes and con.between_nodes == 0 and not con.per_interval:
                raise ValueError(f"Problem {self.name!r}: constraint {con.name!r} is imposed nowhere")
            nodes = _as_nodes(con.nodes, self.N + 1)
            if nodes.size == 0 or nodes.min() < 0 or nodes.max() > self.N:
                raise ValueError(
                    f"Problem {self.name!r}: constraint {con.name!r} has nodes outside 0..{self.N}: {con.nodes!r}"
                )

    def node_indices(self, item: NonconvexConstraint | NonconvexCost) -> np.ndarray:
        """The node indices where a non-convex constraint or cost applies."""
        return _as_nodes(item.nodes, self.N + 1)

    def interval_indices(self, con: NonconvexConstraint) -> np.ndarray:
        """The intervals ``k`` (nodes ``k`` and ``k + 1`` both in the constraint's
        nodes) where a constraint with ``between_nodes > 0`` (or ``per_interval``)
        is also imposed."""
        nodes = set(self.node_indices(con).tolist())
        return np.array([k for k in range(self.N) if k in nodes and k + 1 in nodes], dtype=int)

    def constant_values(self, overrides: Mapping[str, Array] | None = None) -> dict[str, np.ndarray]:
        """The runtime constants: defaults updated by ``overrides`` (checked)."""
        values = {k: np.asarray(v, dtype=float) for k, v in self.constants.items()}
        for key, val in (overrides or {}).items():
            if key not in values:
                raise KeyError(
                    f"Problem {self.name!r} has no runtime constant {key!r}; it has {sorted(values)}"
                )
            arr = np.asarray(val, dtype=float)
            if arr.shape != values[key].shape:
                raise ValueError(
                    f"Problem {self.name!r}: constant {key!r} must have shape {values[key].shape}, got {arr.shape}"
                )
            values[key] = arr
        return values


def _check_positive_int(label: str, value: object) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ValueError(f"Problem: {label} must be an int >= 1, got {value!r}")
