"""The PTR loop: compile once (JIT + CVXPY), then solve many times.

    solver = Solver(problem, Settings())   # traces, compiles, canonicalizes
    result = solver.solve()                # warm: only parameter values change
    result = solver.solve(constants={"x0": ...}, guess=...)

Each iteration: solve the convex subproblem about the reference, linearize about
its solution (which the next iteration needs anyway), and stop when the scaled
step, the virtual control and buffers, the true dynamics defect and the
non-convex constraint violation are all below their tolerances.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any, TextIO

import jax
import jax.numpy as jnp
import numpy as np

from ptr.linearize import Model, make_model
from ptr.log import IterationLog
from ptr.problem import Array, ConstraintKind, Guess, Problem, TimeMode
from ptr.result import IterationRecord, Result
from ptr.scaling import AffineScaling, make_scaling
from ptr.settings import COMPILED_FIELDS, Settings
from ptr.status import Status, SubproblemStatus, loop_status
from ptr.subproblem import StructureError, Subproblem


def check_guess(problem: Problem, guess: Guess) -> Guess:
    """Validate a guess's shapes and values; return it as float arrays."""
    if not isinstance(guess, Guess):
        raise TypeError(f"Problem {problem.name!r}: the guess must be a ptr.Guess, got {type(guess).__name__}")
    N = problem.N
    expected = {
        "X": (N + 1, problem.nx),
        "U": (N + 1, problem.nu),
        "s": (N,),
        "p": (problem.n_params,),
    }
    arrays = {}
    for name, shape in expected.items():
        arr = np.asarray(getattr(guess, name), dtype=float)
        if arr.shape != shape:
            raise ValueError(f"Problem {problem.name!r}: guess.{name} must have shape {shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"Problem {problem.name!r}: guess.{name} has non-finite values")
        arrays[name] = arr
    if problem.time_mode is TimeMode.FIXED:
        arrays["s"] = np.full(N, problem.final_time / N)
    elif np.any(arrays["s"] <= 0):
        raise ValueError(f"Problem {problem.name!r}: guess.s must be > 0, got min {arrays['s'].min()}")
    return Guess(**arrays)


class Solver:
    """A compiled PTR solver for one problem instance.

    Construction derives the scaling from the default guess, traces and
    compiles the jitted model (discretization + linearizations) and builds and
    canonicalizes the DPP subproblem. :meth:`solve` then reuses all of it.
    """

    def __init__(self, problem: Problem, settings: Settings | None = None) -> None:
        if not jax.config.jax_enable_x64:
            raise RuntimeError(
                "ptr needs 64-bit JAX: PTR_KEEP_JAX_PRECISION=1 was set and jax_enable_x64 is off; "
                "enable it with jax.config.update('jax_enable_x64', True) before building a Solver"
            )
        self.problem = problem
        self.settings = settings if settings is not None else Settings()
        t0 = time.perf_counter()
        constants = problem.constant_values()
        guess = check_guess(problem, problem.guess(constants))
        self.scaling: AffineScaling = make_scaling(problem, guess)
        jitted = make_model(problem, self.scaling, self.settings.rk4_substeps)
        self._model = jitted.lower(*self._model_args(guess, constants)).compile()
        t1 = time.perf_counter()
        samples = self._structure_samples(guess, constants) if self.settings.sparse_jacobians else ()
        self.subproblem = Subproblem(problem, self.scaling, self.settings, samples)
        self.subproblem.compile()
        t2 = time.perf_counter()
        self.compile_times = {"jit": t1 - t0, "cvxpy": t2 - t1}

    def _structure_samples(self, guess: Guess, constants: Mapping[str, Any], count: int = 3) -> tuple[Model, ...]:
        """The model at the guess and at ``count`` random points of the scaled
        box (every variable at ``center +- scale``, float constants perturbed),
        to find the columns each linearization uses (:mod:`ptr.structure`)."""
        rng = np.random.default_rng(20261212)
        p = self.problem
        samples = [self._evaluate(guess, constants)]
        for _ in range(count):
            shapes = ((p.N + 1, p.nx), (p.N + 1, p.nu), (p.N,), (p.n_params,))
            point = Guess(*self._from_scaled(*(rng.uniform(-1.0, 1.0, shape) for shape in shapes)))
            perturbed = {
                k: (v + rng.normal(0.0, 1.0, np.shape(v)) * np.maximum(1.0, np.abs(v))
                    if np.issubdtype(np.asarray(v).dtype, np.floating) else v)
                for k, v in constants.items()
            }
            samples.append(self._evaluate(point, perturbed))
        return tuple(samples)

    # -- scaling helpers ---------------------------------------------------
    def _to_scaled(self, X: np.ndarray, U: np.ndarray, s: np.ndarray, p: np.ndarray) -> tuple:
        sc = self.scaling
        return (
            (X - sc.x_center) / sc.x_scale,
            (U - sc.u_center) / sc.u_scale,
            (s - sc.s_center) / sc.s_scale,
            (p - sc.p_center) / sc.p_scale if p.size else np.zeros(0),
        )

    def _from_scaled(self, Xh: np.ndarray, Uh: np.ndarray, sh: np.ndarray, ph: np.ndarray) -> tuple:
        sc = self.scaling
        return (
            Xh * sc.x_scale + sc.x_center,
            Uh * sc.u_scale + sc.u_center,
            sh * sc.s_scale + sc.s_center,
            ph * sc.p_scale + sc.p_center if ph.size else np.zeros(0),
        )

    @staticmethod
    def _model_args(guess: Guess, constants: Mapping[str, Any]) -> tuple:
        c = {k: jnp.asarray(v) for k, v in constants.items()}
        return (jnp.asarray(guess.X), jnp.asarray(guess.U), jnp.asarray(guess.s), jnp.asarray(guess.p), c)

    def model(self, guess: Guess, constants: Mapping[str, np.ndarray] | None = None) -> Model:
        """The affine model about ``guess`` (compiled; no re-tracing), as numpy arrays."""
        return self._evaluate(guess, self.problem.constant_values(constants))

    def _evaluate(self, guess: Guess, constants: Mapping[str, Any]) -> Model:
        """Run the compiled model on already-validated constants; block and bring it to numpy."""
        return jax.tree_util.tree_map(np.asarray, self._model(*self._model_args(guess, constants)))

    # -- the loop ------------------------------------------------------------
    def solve(
        self,
        constants: Mapping[str, Array] | None = None,
        guess: Guess | None = None,
        *,
        verbose: bool | None = None,
        stream: TextIO | None = None,
        settings: Settings | None = None,
    ) -> Result:
        """Run PTR from ``guess`` (default: the problem's) with ``constants``.

        ``settings`` replaces the solver's settings for this solve; only the
        loop's may differ (``COMPILED_FIELDS`` of :mod:`ptr.settings` must be
        those the solver was built with), e.g. another starting ``w_tr``.

        Never raises for a solver failure: the Result's status says what
        happened. Bad input (shapes, unknown constants, settings that would
        need another compilation) raises ``ValueError`` or ``KeyError`` naming it.
        """
        problem, sub = self.problem, self.subproblem
        settings = self.settings if settings is None else settings
        for name in COMPILED_FIELDS:
            if getattr(settings, name) != getattr(self.settings, name):
                raise ValueError(
                    f"Solver.solve(settings=...): {name} = {getattr(settings, name)!r} differs from the "
                    f"{getattr(self.settings, name)!r} the solver was compiled with; build a new Solver for it"
                )
        t_start = time.perf_counter()
        values = problem.constant_values(constants)
        ref = check_guess(problem, guess if guess is not None else problem.guess(values))
        c = {k: jnp.asarray(v) for k, v in values.items()}  # once per solve, not per iteration
        log = IterationLog(problem.name, settings.verbose if verbose is None else verbose, stream)
        log.header()

        t0 = time.perf_counter()
        model = self._evaluate(ref, c)
        t_disc_first = time.perf_counter() - t0
        ref_h = self._to_scaled(*ref)
        history: list[IterationRecord] = []
        extra: dict[str, np.ndarray] = {}
        status, message = Status.MAX_ITERATIONS, Status.MAX_ITERATIONS.message
        cost = float("nan")
        w_tr = settings.w_tr
        last_step: np.ndarray | None = None
        retries = 0
        watch = _StallWatch(settings)

        for it in range(1, settings.max_iterations + 1):
            t_it = time.perf_counter()
            u_weight = (
                input_weights(ref.s)
                if settings.tr_inputs_by_interval and problem.time_mode is TimeMode.FREE_PER_INTERVAL
                else None
            )
            t_update0 = time.perf_counter()
            try:
                sub.update(model, *ref_h, values, w_tr, u_weight)
            except StructureError as err:
                status, message = Status.SUBPROBLEM_FAILED, f"iteration {it}: {err}"
                break
            t_solve0 = time.perf_counter()
            t_update = t_solve0 - t_update0
            sol = sub.solve()
            t_solve = time.perf_counter() - t_solve0
            if not sol.status.usable:
                status = loop_status(sol.status)
                message = f"iteration {it}: {status.message} ({sol.message})"
                nan = float("nan")
                history.append(
                    IterationRecord(
                        iteration=it, cost=nan, defect=nan, vc=nan, vb=nan, violation=nan, tr=nan, step=nan,
                        w_tr=w_tr, subproblem=sol.status, t_discretize=0.0,
                        t_solve=t_solve, t_solver=sol.solver_time, t_update=t_update,
                        t_other=time.perf_counter() - t_it - t_solve - t_update,
                    )
                )
                log.row(history[-1])
                # A numerical failure of the backend (not infeasibility) is
                # retried from the same reference with a stiffer trust region.
                if sol.status is SubproblemStatus.FAILED and retries < settings.subproblem_retries:
                    retries += 1
                    w_tr = min(w_tr * settings.tr_factor**2, settings.w_tr_max)
                    continue
                break
            retries = 0
            new_h = (sol.Xh, sol.Uh, sol.sh, sol.ph)
            new = Guess(*self._from_scaled(*new_h))
            t_disc0 = time.perf_counter()
            new_model = self._evaluate(new, c)
            t_disc = time.perf_counter() - t_disc0
            step = max(float(np.max(np.abs(a - b))) if a.size else 0.0 for a, b in zip(new_h, ref_h, strict=True))
            defect = float(np.max(np.abs(new_model.defect)))
            violation = _violation(problem, new_model)
            # Relative error of the linear model over this step: the true defect
            # x_next - x_{k+1} beyond what the virtual control accounted for (the
            # subproblem enforces x_{k+1} = linear model + nu), over the step.
            model_error = float(np.max(np.abs(new_model.defect + sol.nu))) / step if step > 0 else 0.0
            t_other = max(time.perf_counter() - t_it - t_update - t_solve - t_disc, 0.0)
            record = IterationRecord(
                iteration=it, cost=sol.cost, defect=defect, vc=sol.vc_l1, vb=sol.vb_l1, violation=violation,
                tr=sol.tr_term, step=step, w_tr=w_tr, subproblem=sol.status,
                t_discretize=t_disc, t_update=t_update, t_solve=t_solve, t_solver=sol.solver_time,
                t_other=t_other,
            )
            history.append(record)
            log.row(record)
            if settings.adapt_w_tr:
                this_step = np.concatenate([(a - b).ravel() for a, b in zip(new_h, ref_h, strict=True)])
                w_tr = _adapt_weight(w_tr, this_step, last_step, model_error, settings)
                last_step = this_step
            ref, ref_h, model, extra = new, new_h, new_model, sol.extra
            settled = abs(sol.cost - cost) <= settings.tol_cost * max(1.0, abs(cost)) if it > 1 else False
            cost = sol.cost
            if (
                (step <= settings.tol_step or settled)
                and sol.vc_l1 <= settings.tol_vc
                and sol.vb_l1 <= settings.tol_vb
                and defect <= settings.tol_defect
                and violation <= settings.tol_feasibility
            ):
                status = Status.CONVERGED
                reason = (
                    f"step {step:.2e} <= tol_step" if step <= settings.tol_step
                    else f"cost change <= tol_cost = {settings.tol_cost:g} (relative)"
                )
                message = f"{Status.CONVERGED.message} ({reason})"
                break
            stuck_for = watch.stuck(w_tr, step, max(defect, sol.vc_l1, sol.vb_l1, violation))
            if stuck_for:
                status = Status.STALLED
                message = (
                    f"iteration {it}: {Status.STALLED.message} ({stuck_for} iterations with w_tr = {w_tr:g} "
                    f"and the step at most {max(step, settings.tol_step):.2e}: "
                    f"defect {defect:.2e}, virtual control {sol.vc_l1:.2e}, buffers {sol.vb_l1:.2e}, "
                    f"violation {violation:.2e})"
                )
                break
            if watch.flat_cost(cost):
                w_tr = min(w_tr * settings.tr_factor, settings.w_tr_max)

        t_total = time.perf_counter() - t_start
        timings = {
            "discretize": t_disc_first + sum(r.t_discretize for r in history),
            "update": sum(r.t_update for r in history),
            "solve": sum(r.t_solve for r in history),
            "solver": float(np.nansum([r.t_solver for r in history])),
            "total": t_total,
        }
        timings["overhead"] = t_total - timings["discretize"] - timings["update"] - timings["solve"]
        result = Result(
            status=status,
            message=message,
            X=ref.X,
            U=ref.U,
            s=ref.s,
            p=ref.p,
            extra=extra,
            t=problem.time_offset + np.concatenate([[0.0], np.cumsum(ref.s)]),
            cost=cost,
            iterations=len(history),
            history=tuple(history),
            timings=timings,
            defect=float(np.max(np.abs(model.defect))),
            violation=_violation(problem, model),
            problem_name=problem.name,
            constants=values,
        )
        log.footer(
            f"{status.label} after {result.iterations} iterations in {1e3 * t_total:.1f} ms: {message}"
        )
        return result


#: Range of the per-node input trust-region factors: an input next to
#: intervals of a second (where the mean is minutes) would otherwise be nearly
#: free, and the subproblem near-degenerate in it (Clarabel then returns
#: inaccurate solutions and the iterates chatter).
INPUT_WEIGHT_RANGE = (0.25, 4.0)


def input_weights(s: np.ndarray) -> np.ndarray:
    """``[N+1]``: how long each node's input acts, ``(s_{k-1} + s_k) / 2``
    (one interval at the ends), over the mean interval, within
    ``INPUT_WEIGHT_RANGE`` (``Settings.tr_inputs_by_interval``)."""
    s = np.asarray(s, float)
    padded = np.concatenate([[s[0]], s, [s[-1]]])
    return np.clip(0.5 * (padded[:-1] + padded[1:]) / np.mean(s), INPUT_WEIGHT_RANGE[0], INPUT_WEIGHT_RANGE[1])


class _StallWatch:
    """The loop's two watches over the accepted iterations of one solve:
    ``Settings.stuck_iterations`` (stuck at an infeasible point: stop) and
    ``Settings.tr_stall_iterations`` (a settled cost, not converged: stiffen)."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.stuck_count = 0  # iterations in a row at w_tr_max or with a step below tol_step
        self.infeasibility_then = float("inf")  # the infeasibility when that stretch began
        self.costs: list[float] = []  # since the last stiffening

    def stuck(self, w_tr: float, step: float, infeasibility: float) -> int:
        """The length of the stuck stretch when the solve should stop, else 0."""
        st = self.settings
        if not st.stuck_iterations or not (w_tr >= st.w_tr_max or step <= st.tol_step):
            self.stuck_count = 0
            return 0
        self.stuck_count += 1
        if self.stuck_count == 1:
            self.infeasibility_then = infeasibility
        if self.stuck_count < st.stuck_iterations:
            return 0
        if infeasibility > 0.9 * self.infeasibility_then:
            return self.stuck_count
        self.stuck_count = 0  # still improving: watch the next stretch
        return 0

    def flat_cost(self, cost: float) -> bool:
        """Whether the cost has settled over the last ``tr_stall_iterations`` iterations."""
        n = self.settings.tr_stall_iterations
        if not n:
            return False
        self.costs = [*self.costs[-(n - 1):], cost] if n > 1 else [cost]
        settled = max(self.costs) - min(self.costs) <= n * self.settings.tol_cost * max(1.0, abs(cost))
        if len(self.costs) == n and settled:
            self.costs = []
            return True
        return False


def _adapt_weight(
    w_tr: float, step: np.ndarray, last: np.ndarray | None, model_error: float, settings: Settings
) -> float:
    """One update of the trust-region weight (``Settings.adapt_w_tr``).

    ``model_error`` is the dynamics defect after the step that the virtual
    control does not account for, over the step (both scaled, infinity norms):
    the relative error of the linearization over that step. Above
    ``tr_model_error`` the step went beyond where the linearization holds:
    stiffen. A step that reverses the previous one means the iterates
    oscillate: stiffen. A step that continues the previous one without
    shrinking much (to less than half), while the linearization is accurate
    (error below a tenth of ``tr_model_error``), means they crawl at the pace
    the trust region allows: relax. Anything else: keep.
    """
    if model_error > settings.tr_model_error:
        return min(w_tr * settings.tr_factor, settings.w_tr_max)
    if last is None:
        return w_tr
    n_step, n_last = float(np.linalg.norm(step)), float(np.linalg.norm(last))
    if n_step == 0.0 or n_last == 0.0:
        return w_tr
    cosine = float(step @ last) / (n_step * n_last)
    if cosine < -settings.tr_cosine:
        return min(w_tr * settings.tr_factor, settings.w_tr_max)
    crawling = cosine > settings.tr_crawl_cosine and n_step > settings.tr_crawl_ratio * n_last
    if crawling and model_error < 0.1 * settings.tr_model_error:
        return max(w_tr / settings.tr_factor, settings.w_tr_min)
    return w_tr


def _violation(problem: Problem, model: Model) -> float:
    """Largest scaled violation of the non-convex constraints at the model's
    reference, at the nodes and between them."""
    worst = 0.0
    for con, at_nodes, between in zip(
        problem.nonconvex_constraints, model.constraints, model.interval_constraints, strict=True
    ):
        for lin in (at_nodes, between):
            val = np.asarray(lin.value)
            if val.size:
                v = np.max(val) if con.kind is ConstraintKind.INEQUALITY else np.max(np.abs(val))
                worst = max(worst, float(v))
    return worst


def solve(problem: Problem, settings: Settings | None = None, **kwargs: object) -> Result:
    """Compile a :class:`Solver` for ``problem`` and solve it once."""
    return Solver(problem, settings).solve(**kwargs)
