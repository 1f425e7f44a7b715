"""The PTR loop: compile once (JIT + CVXPY), then solve many times.

    solver = Solver(problem, Settings())   # traces, compiles, canonicalizes
    result = solver.solve()                # warm: only parameter values change
    result = solver.solve(constants={"x0": ...}, guess=...)

One PTR iteration (:meth:`Solver.step`) over an explicit, immutable
:class:`PTRState`:

1. solve the convex subproblem about the reference: linearized dynamics
   (eq. 23) and constraints, the curvature of the Lagrangian from the last
   multipliers, the soft trust region in the Gauss-Newton metric
   (:mod:`ptr.curvature`);
2. evaluate the true, nonlinear merit function at its solution
   (:mod:`ptr.merit`) and the ratio ``rho`` of the actual to the predicted
   decrease; if ``rho`` is poor, try the second-order correction;
3. accept or reject the step, and update the trust-region weight
   (:class:`ptr.settings.TrustRegion`);
4. test convergence (:meth:`Solver.terminate`): the predicted decrease, the
   true defect, the non-convex violation and the virtual control and buffers
   all below their tolerances.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any, NamedTuple, TextIO

import jax
import jax.numpy as jnp
import numpy as np

from ptr.curvature import (
    Multipliers,
    curvature_substeps,
    dynamics_metric,
    final_time_weight,
    free_curvature_entries,
    make_lagrangian_hessian,
    psd_factor,
    with_dilation_term,
)
from ptr.linearize import Model, constraint_output_sizes, make_model
from ptr.log import IterationLog
from ptr.merit import Infeasibility, infeasibility, merit, penalty_weight
from ptr.problem import Array, Guess, Problem, TimeMode
from ptr.result import IterationRecord, Result
from ptr.scaling import AffineScaling, make_scaling
from ptr.settings import COMPILED_FIELDS, Settings, TrustMetric
from ptr.status import Status, SubproblemStatus
from ptr.structure import Structure, problem_structure
from ptr.subproblem import StructureError, Subproblem, SubproblemSolution, pack

#: Below this magnitude the cost at the guess is taken as zero and the cost scale is 1.
COST_SCALE_FLOOR = 1e-6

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


class PTRState(NamedTuple):
    """The loop's state between two iterations (immutable; each step returns a new one).

    Attributes:
        ref: the reference in physical units; ref_h: the same scaled.
        model: the affine model about it (:class:`ptr.linearize.Model`).
        cost: the true cost at the reference (``nan`` at a guess whose convex
            cost cannot be evaluated).
        infeas: its scaled defects and violations.
        extra: the plugin's extra convex variables at the reference.
        multipliers: the subproblem's multipliers at the reference (``None``
            before the first accepted step: no curvature yet).
        w_tr: the trust-region weight the next subproblem uses.
        curvature_weight: what the rule scales the curvature term by (``(0, 1]``).
        cost_scale: the normalization of the cost for this solve.
        iteration: iterations done; accepted: steps accepted.
        trusted: the reference satisfies the convex constraints (every
            subproblem solution does; a guess may not), so the merit function
            may judge a step from it.
        failures: consecutive steps refused for a failed subproblem or a
            non-finite model (reset by an accepted step).
        last_issue: the latest such failure, for the final message.
        stop: set when nothing can continue the solve (an infeasible convex
            part, a linearization outside its analyzed structure).
        recent: ``(cost, infeas)`` of the references before this one, latest
            first, at most ``TrustRegion.memory`` (the non-monotone test's).
        hessian: ``(intervals, nodes)``, the factors of the convexified
            Hessian blocks of the Lagrangian at the reference with its
            multipliers (unscaled by ``curvature_weight``), once computed: kept
            after a refused step or a failed subproblem, whose successor has the
            same reference and multipliers (``None``: computed when needed).
    """

    ref: Guess
    ref_h: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    model: Model
    cost: float
    infeas: Infeasibility
    extra: dict[str, np.ndarray]
    multipliers: Multipliers | None
    w_tr: float
    cost_scale: float
    iteration: int
    accepted: int
    trusted: bool
    failures: int
    last_issue: str
    stop: tuple[Status, str] | None = None
    curvature_weight: float = 1.0
    recent: tuple[tuple[float, Infeasibility], ...] = ()
    hessian: tuple[np.ndarray, np.ndarray] | None = None


class _Trial(NamedTuple):
    """A subproblem solution evaluated with the nonlinear functions."""

    sol: SubproblemSolution
    point: Guess
    point_h: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    model: Model
    cost: float
    infeas: Infeasibility
    problem: str  # a non-finite function's name, or ""


class Solver:
    """A compiled PTR solver for one problem instance.

    Construction derives the scaling from the default guess, traces and
    compiles the jitted model (discretization + linearizations) and the
    Hessian of the Lagrangian, and builds and canonicalizes the DPP
    subproblem. :meth:`solve` then reuses all of it.
    """

    def __init__(self, problem: Problem, settings: Settings | None = None) -> None:
        if not jax.config.jax_enable_x64:
            raise RuntimeError(
                "ptr needs 64-bit JAX: PTR_KEEP_JAX_PRECISION=1 was set and jax_enable_x64 is off; "
                "enable it with jax.config.update('jax_enable_x64', True) before building a Solver"
            )
        self.problem = problem
        self.settings = settings if settings is not None else Settings()
        if not self.settings.solver.available():
            raise ValueError(f"Settings.solver {self.settings.solver.name} is not installed for CVXPY on this machine")
        t0 = time.perf_counter()
        constants = problem.constant_values()
        guess = check_guess(problem, problem.guess(constants))
        self.scaling: AffineScaling = make_scaling(problem, guess)
        jitted = make_model(problem, self.scaling, self.settings.rk4_substeps)
        self._model = jitted.lower(*self._model_args(guess, constants)).compile()
        t_structure = time.perf_counter()
        #: The columns each linearization can use and is not affine in (:mod:`ptr.structure`).
        self.structure: Structure = problem_structure(problem, self.settings.rk4_substeps)
        t_structure = time.perf_counter() - t_structure
        self._hessian, curvature_columns = self._compile_curvature(guess, constants, self.structure)
        t1 = time.perf_counter()
        self.subproblem = Subproblem(problem, self.scaling, self.settings,
                                     self.structure if self.settings.sparse_jacobians else None, curvature_columns)
        self.subproblem.compile()
        t2 = time.perf_counter()
        #: Seconds: ``jit`` everything before the subproblem (``structure``, the analysis, included), ``cvxpy`` it.
        self.compile_times = {"jit": t1 - t0, "cvxpy": t2 - t1, "structure": t_structure}

    # -- build ------------------------------------------------------------
    def _compile_curvature(self, guess: Guess, constants: Mapping[str, Any], structure: Structure):
        """The compiled Hessian of the Lagrangian (:mod:`ptr.curvature`), and
        the packed interval and node columns it differentiates: those in which
        some linearization is not affine (:mod:`ptr.structure`; a column every
        function is affine in has no curvature)."""
        pb = self.problem
        if not self.settings.curvature:
            return None, None
        n_con = len(pb.nonconvex_constraints)
        own: dict[str | int, np.ndarray] = {"dynamics": structure.curvature_columns("dynamics")}
        for i in range(n_con):
            own[i] = structure.curvature_columns("interval_constraints", i)
        node_sets = [structure.curvature_columns("constraints", i) for i in range(n_con)]
        node_sets += [structure.curvature_columns("costs", j) for j in range(len(pb.nonconvex_costs))]
        interval_cols = np.unique(np.concatenate([np.zeros(0, int), *own.values()]))
        node_cols = np.unique(np.concatenate([np.zeros(0, int), *node_sets]))
        if pb.time_mode is TimeMode.FIXED:  # s_k is data, not a variable: no curvature along it
            interval_cols = interval_cols[interval_cols != pb.nx + 2 * pb.nu]
        if not interval_cols.size and not node_cols.size:
            return None, None
        self._curvature_free = free_curvature_entries(pb, interval_cols, node_cols)
        hessian = make_lagrangian_hessian(pb, self.scaling, curvature_substeps(self.settings.rk4_substeps),
                                          interval_cols, node_cols, own)
        compiled = hessian.lower(*self._model_args(guess, constants),
                                 self._random_multipliers(np.random.default_rng(0))).compile()
        return compiled, (interval_cols, node_cols)

    def _random_multipliers(self, rng: np.random.Generator) -> Multipliers:
        pb = self.problem
        sizes = constraint_output_sizes(pb, self.scaling)
        return Multipliers(
            rng.normal(size=(pb.N, pb.nx)),
            tuple(rng.normal(size=(pb.N, m * con.on_intervals)) for con, m in zip(pb.nonconvex_constraints, sizes,
                                                                                  strict=True)),
            tuple(rng.normal(size=(pb.N + 1, m)) for m in sizes),
        )

    @staticmethod
    def _model_args(guess: Guess, constants: Mapping[str, Any]) -> tuple:
        """The arguments of the compiled model and Hessian: ``(X, U, s, p, constants)``.

        A compiled executable takes numpy arrays as they are (same dtype, same
        shape: the same input as their ``jnp.asarray``), so arrays are passed
        through; a ``jnp.asarray`` each would be one un-jitted dispatch per
        array per call. Anything else (a list, a Python number) is converted
        as before."""
        return (_device_input(guess.X), _device_input(guess.U), _device_input(guess.s), _device_input(guess.p),
                {k: _device_input(v) for k, v in constants.items()})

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
        those the solver was built with), e.g. another trust-region rule.

        Never raises for a solver failure: the Result's status says what
        happened. Bad input (shapes, unknown constants, settings that would
        need another compilation) raises ``ValueError`` or ``KeyError`` naming it.
        """
        settings = self.settings if settings is None else settings
        for name in COMPILED_FIELDS:
            if getattr(settings, name) != getattr(self.settings, name):
                raise ValueError(
                    f"Solver.solve(settings=...): {name} = {getattr(settings, name)!r} differs from the "
                    f"{getattr(self.settings, name)!r} the solver was compiled with; build a new Solver for it"
                )
        if (settings.trust_region.final_time > 0 and self.problem.time_mode is not TimeMode.FIXED
                and not self.subproblem.final_time_term):
            raise ValueError(
                f"Solver.solve(settings=...): TrustRegion.final_time = {settings.trust_region.final_time!r} needs "
                "the term in the subproblem, and the solver was built with final_time = 0; build a new Solver "
                "with it (any weight > 0 can then be set per solve)"
            )
        t_start = time.perf_counter()
        values = self.problem.constant_values(constants)
        log = IterationLog(self.problem.name, settings.verbose if verbose is None else verbose, stream)
        log.header()
        state = self.init(values, guess, settings)
        history: list[IterationRecord] = []
        outcome = state.stop
        while outcome is None:
            state, record = self.step(state, values, settings)
            history.append(record)
            log.row(record)
            outcome = self.terminate(state, record, settings)
        result = self.postprocess(state, outcome, values, tuple(history), time.perf_counter() - t_start)
        log.footer(f"{result.status.label} after {result.iterations} iterations ({result.accepted} accepted) in "
                   f"{1e3 * result.timings['total']:.1f} ms: {result.message}")
        return result

    def init(self, constants: Mapping[str, np.ndarray], guess: Guess | None, settings: Settings) -> PTRState:
        """The state at the guess: its model, its cost (which sets the cost scale)."""
        pb = self.problem
        ref = check_guess(pb, guess if guess is not None else pb.guess(constants))
        model = self._evaluate(ref, constants)
        ref_h = self.scaling.to_scaled(*ref)
        cost, trusted = self.subproblem.evaluate_at(ref_h, model, constants)
        scale = abs(cost) if np.isfinite(cost) and abs(cost) >= COST_SCALE_FLOOR else 1.0
        infeas = infeasibility(pb, model)
        issue = _nonfinite(pb, model, 0.0 if np.isnan(cost) and trusted is False else cost)
        stop = None if not issue else (Status.NONFINITE, issue.replace("the step's point", "the initial guess"))
        return PTRState(ref=ref, ref_h=ref_h, model=model, cost=cost, infeas=infeas, extra={},
                        multipliers=None, w_tr=settings.trust_region.w_tr, cost_scale=scale, iteration=0,
                        accepted=0, trusted=trusted, failures=0, last_issue=issue, stop=stop)

    def step(self, state: PTRState, constants: Mapping[str, np.ndarray],
             settings: Settings) -> tuple[PTRState, IterationRecord]:
        """One PTR iteration from ``state``: a new state and its record."""
        rule, sub = settings.trust_region, self.subproblem
        timer = _Timer()
        with timer("discretize"):
            if state.hessian is None:  # kept in the state: a refused step's successor takes it
                state = state._replace(hessian=self._hessian_at(state.ref, state.multipliers, constants))
            curvature = self._curvature(state, state.hessian)
            metric = (dynamics_metric(self.problem, state.model.dyn_coeff)
                      if rule.metric is TrustMetric.DYNAMICS else None)
            if rule.dilation > 0 and self.problem.time_mode is not TimeMode.FIXED:
                metric = with_dilation_term(metric or tuple(np.ones(np.shape(r)) for r in state.ref_h),
                                            state.ref.s, self.scaling.s_scale, rule.dilation)
            final_time = (final_time_weight(state.ref.s, self.scaling.s_scale, rule.final_time)
                          if sub.final_time_term else 0.0)
        with timer("update"):
            try:
                weights = {"w_tr": state.cost_scale * state.w_tr, "w_vc": state.cost_scale * settings.w_vc,
                           "w_vb": state.cost_scale * settings.w_vb, "curvature": curvature,
                           "final_time": final_time}
                sub.update(state.model, state.ref_h, constants, metric=metric, **weights)
            except StructureError as err:
                return self._refuse(state, SubproblemStatus.FAILED, str(err), rule, timer,
                                    stop=Status.SUBPROBLEM_FAILED)
        with timer("solve"):
            sol = sub.solve()
        if not sol.status.usable:
            return self._refuse(state, sol.status, sol.message, rule, timer,
                                stop=Status.SUBPROBLEM_INFEASIBLE if sol.status is SubproblemStatus.INFEASIBLE
                                else None)
        multipliers = sub.multipliers() if self._hessian is not None else None
        mu = penalty_weight(sub.duals())
        with timer("discretize"):
            trial = self._evaluate_trial(sol, constants)

        def judged(mu: float) -> tuple[float, float, float]:
            """``(phi_ref, predicted, rho)`` of the first solve's step with the penalty ``mu``."""
            phi_ref = merit(state.cost, state.infeas, mu)
            predicted = phi_ref - (sol.cost + sol.curvature + mu * (sol.vc_l1 + sol.vb_l1))
            return phi_ref, predicted, _ratio(phi_ref, merit(trial.cost, trial.infeas, mu), predicted, trial.problem)

        phi_ref, predicted, rho = judged(mu)
        corrected = False
        if state.trusted and rule.wants_correction(rho) and not trial.problem:
            with timer("solve"):
                sub.shift_rows(*self._linearization_error(state, trial))
                sol2 = sub.solve()
            if sol2.status.usable:
                with timer("discretize"):
                    trial2 = self._evaluate_trial(sol2, constants)
                # Both steps are judged with a penalty at least the larger solve's multipliers
                # (the exact-penalty threshold of the step that may be taken).
                mu = max(mu, penalty_weight(sub.duals()))
                phi_ref, predicted, rho = judged(mu)
                rho2 = _ratio(phi_ref, merit(trial2.cost, trial2.infeas, mu), predicted, trial2.problem)
                if rho2 > rho:
                    trial, rho, corrected = trial2, rho2, True
                    multipliers = sub.multipliers() if self._hessian is not None else None
        accepted, w_next, kappa = rule.judge(rho, state.w_tr, state.curvature_weight)
        nonmonotone = False
        if (state.trusted and not accepted and not trial.problem and predicted > 0 and state.recent
                and trial.sol.vc_max <= settings.tol_virtual and trial.sol.vb_max <= settings.tol_virtual):
            worst = max(phi_ref, *(merit(c, inf, mu) for c, inf in state.recent))
            accepted, w_next, kappa = rule.nonmonotone(
                _ratio(worst, merit(trial.cost, trial.infeas, mu), predicted, ""), state.w_tr)
            nonmonotone = accepted
        if not state.trusted:
            # A guess off the convex constraints is no reference to judge a step
            # from: its step is taken (unless it is not finite), and predicts nothing.
            accepted, w_next = (True, state.w_tr) if not trial.problem else (False, w_next)
            predicted, rho = float("nan"), (float("nan") if not trial.problem else -np.inf)
        phi_trial = merit(trial.cost, trial.infeas, mu)
        units = state.cost_scale
        if (state.trusted and not accepted and not trial.problem
                and takes_refused_step(predicted / units, (phi_trial - phi_ref) / units, state, trial.infeas,
                                       trial.sol.vc_max, trial.sol.vb_max, settings)):
            accepted, w_next = True, state.w_tr
        record = IterationRecord(
            iteration=state.iteration + 1, accepted=accepted, cost=trial.cost,
            merit=phi_trial / units, predicted=predicted / units, actual=(phi_ref - phi_trial) / units,
            rho=rho, mu=mu, defect=trial.infeas.defect_max, violation=trial.infeas.violation_max,
            vc=trial.sol.vc_max, vb=trial.sol.vb_max,
            step=max((float(np.max(np.abs(a - b))) for a, b in zip(trial.point_h, state.ref_h, strict=True)
                      if a.size), default=0.0),
            w_tr=state.w_tr, corrected=corrected, subproblem=trial.sol.status, nonmonotone=nonmonotone,
            **timer.split(trial.sol.solver_time),
        )
        if trial.problem:
            state = state._replace(failures=state.failures + 1, last_issue=trial.problem)
        if not accepted:
            return state._replace(iteration=state.iteration + 1, w_tr=w_next, curvature_weight=kappa), record
        recent = ((state.cost, state.infeas), *state.recent)[:rule.memory] if state.trusted else ()
        return PTRState(
            recent=recent,
            ref=trial.point, ref_h=trial.point_h, model=trial.model, cost=trial.cost, infeas=trial.infeas,
            extra=trial.sol.extra, multipliers=multipliers, w_tr=w_next, cost_scale=state.cost_scale,
            iteration=state.iteration + 1, accepted=state.accepted + 1, trusted=True, failures=0, last_issue="",
            curvature_weight=kappa,
        ), record

    def terminate(self, state: PTRState, record: IterationRecord, settings: Settings) -> tuple[Status, str] | None:
        """``(status, message)`` when the loop should stop after ``record``, else ``None``."""
        rule = settings.trust_region
        if state.stop is not None:
            return state.stop
        # The predicted decrease, scaled to the starting weight: a small step
        # that a stiffened trust region forced is not a stationary point.
        optimal = (record.subproblem.usable
                   and _settled(record.predicted, record.w_tr, state.cost, state.cost_scale, settings))
        if optimal and (record.accepted or state.trusted):
            here = state.infeas if not record.accepted else None
            if _feasible(here, record, settings):
                return Status.CONVERGED, (f"{Status.CONVERGED.message} (predicted decrease "
                                          f"{record.predicted:.1e} of the normalized cost)")
            if record.vc > settings.tol_virtual or record.vb > settings.tol_virtual:
                # Nothing left to gain, and the linearization cannot reach feasibility.
                return Status.STALLED, (f"iteration {record.iteration}: no step the linearization can see "
                                        "improves the merit function, and it cannot reach feasibility (its "
                                        "virtual control or buffers stay in use): a local minimum of the "
                                        "infeasibility; the problem may be infeasible, or try a better guess "
                                        f"(defect {state.infeas.defect_max:.2e}, violation "
                                        f"{state.infeas.violation_max:.2e}, virtual control {record.vc:.2e})")
        if not record.accepted and record.w_tr >= rule.w_tr_max:
            if state.last_issue.startswith("non-finite"):
                return Status.NONFINITE, f"iteration {record.iteration}: {state.last_issue}"
            if not record.subproblem.usable:
                status = (Status.SUBPROBLEM_UNBOUNDED if record.subproblem is SubproblemStatus.UNBOUNDED
                          else Status.SUBPROBLEM_FAILED)
                return status, f"iteration {record.iteration}: {status.message} ({state.last_issue})"
            return Status.STALLED, (f"iteration {record.iteration}: {Status.STALLED.message} (defect "
                                    f"{state.infeas.defect_max:.2e}, violation {state.infeas.violation_max:.2e})")
        if record.iteration >= settings.max_iterations:
            return Status.MAX_ITERATIONS, Status.MAX_ITERATIONS.message
        return None

    def postprocess(self, state: PTRState, outcome: tuple[Status, str], constants: Mapping[str, np.ndarray],
                    history: tuple[IterationRecord, ...], total: float) -> Result:
        """The :class:`ptr.result.Result` of a finished loop."""
        status, message = outcome
        timings = {
            "discretize": sum(r.t_discretize for r in history),
            "update": sum(r.t_update for r in history),
            "solve": sum(r.t_solve for r in history),
            "solver": float(np.nansum([r.t_solver for r in history])),
            "total": total,
        }
        timings["overhead"] = total - timings["discretize"] - timings["update"] - timings["solve"]
        ref = state.ref
        return Result(
            status=status, message=message, X=ref.X, U=ref.U, s=ref.s, p=ref.p, extra=state.extra,
            t=self.problem.time_offset + np.concatenate([[0.0], np.cumsum(ref.s)]), cost=state.cost,
            iterations=len(history), history=history, timings=timings, defect=state.infeas.defect_max,
            violation=state.infeas.violation_max, cost_scale=state.cost_scale, accepted=state.accepted,
            problem_name=self.problem.name, constants=dict(constants),
        )

    # -- pieces of a step ----------------------------------------------------
    def _hessian_at(self, point: Guess, multipliers: Multipliers | None,
                    constants: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
        """``(intervals, nodes)``: the factors of the convexified Hessian blocks
        at ``point`` with ``multipliers`` (none before any multipliers)."""
        if self._hessian is None or multipliers is None:
            return None
        H = self._hessian(*self._model_args(point, constants), multipliers)
        free_i, free_n = self._curvature_free
        return psd_factor(np.asarray(H.interval) * free_i), psd_factor(np.asarray(H.node) * free_n)

    @staticmethod
    def _curvature(state: PTRState, hessian: tuple[np.ndarray, np.ndarray] | None) -> dict[str, np.ndarray] | None:
        """The curvature term's factors at the reference, scaled by the rule's
        curvature weight (none before any multipliers)."""
        if hessian is None:
            return None
        root = np.sqrt(state.curvature_weight)
        return {"intervals": root * hessian[0], "nodes": root * hessian[1]}

    def _evaluate_trial(self, sol: SubproblemSolution, constants: Mapping[str, np.ndarray]) -> _Trial:
        """The nonlinear functions at a subproblem's solution."""
        point_h = sol.scaled
        point = Guess(*self.scaling.from_scaled(*point_h))
        model = self._evaluate(point, constants)
        cost = sol.convex_cost + sum(float(np.sum(lin.value)) for lin in model.costs)
        infeas = infeasibility(self.problem, model)
        return _Trial(sol, point, point_h, model, cost, infeas, _nonfinite(self.problem, model, cost))

    def _linearization_error(self, state: PTRState, trial: _Trial) -> tuple[np.ndarray, dict[int, np.ndarray]]:
        """The true rows minus their linearization about the reference, at the
        trial point: the shifts of the second-order correction."""
        dynamics = np.asarray(trial.model.defect, float).ravel() + np.asarray(trial.sol.nu, float).ravel()
        packed = pack(self.problem, trial.point_h)
        shifts = {}
        for index, (_G, _g0, field_name, i, _cols) in enumerate(self.subproblem.con_groups):
            lin_ref = getattr(state.model, field_name)[i]
            true = np.asarray(getattr(trial.model, field_name)[i].value, float)
            con = self.problem.nonconvex_constraints[i]
            if field_name == "constraints":
                rows = packed["nodes"][self.problem.node_indices(con)]
            else:
                rows = packed["intervals"][self.problem.interval_indices(con)]
            coeff = np.asarray(lin_ref.coeff, float)
            rows = np.repeat(rows, coeff.shape[0] // max(rows.shape[0], 1), axis=0)
            shifts[index] = true - (np.einsum("ij,ij->i", coeff, rows) + np.asarray(lin_ref.offset, float))
        return dynamics, shifts

    def _refuse(self, state: PTRState, status: SubproblemStatus, message: str, rule: Any, timer: _Timer,
                stop: Status | None) -> tuple[PTRState, IterationRecord]:
        """A step the subproblem could not give: refused and the trust region
        stiffened, or the solve stopped with ``stop`` when nothing can help."""
        nan = float("nan")
        record = IterationRecord(
            iteration=state.iteration + 1, accepted=False, cost=nan, merit=nan,
            predicted=nan, actual=nan, rho=nan, mu=nan, defect=nan, violation=nan, vc=nan, vb=nan, step=nan,
            w_tr=state.w_tr, corrected=False, subproblem=status, **timer.split(nan),
        )
        halt = None if stop is None else (stop, f"iteration {record.iteration}: {stop.message} ({message})")
        return state._replace(iteration=state.iteration + 1, w_tr=rule.judge(-np.inf, state.w_tr)[1],
                              curvature_weight=1.0, failures=state.failures + 1, last_issue=message,
                              stop=halt), record


def _device_input(value: Any) -> Any:
    """``value`` itself when it is already an array a compiled executable takes, else ``jnp.asarray(value)``."""
    return value if isinstance(value, (np.ndarray, jax.Array)) else jnp.asarray(value)


def _ratio(phi_ref: float, phi_new: float, predicted: float, problem: str) -> float:
    """``rho = actual / predicted`` (``-inf`` for a non-finite point or a step that predicts nothing)."""
    if problem or not np.isfinite(phi_new):
        return -np.inf
    actual = phi_ref - phi_new
    if predicted > 0:
        return actual / predicted
    scale = max(abs(phi_ref), 1.0)
    return 1.0 if abs(actual) <= 1e-12 * scale and abs(predicted) <= 1e-12 * scale else -np.inf


def _noise(cost: float, cost_scale: float, settings: Settings) -> float:
    """The stopping test's scale of a merit change, in normalized cost units."""
    return settings.tol_optimality * max(1.0, abs(cost) / cost_scale)


def _settled(predicted: float, w_tr: float, cost: float, cost_scale: float, settings: Settings) -> bool:
    """The stopping test's optimality part: the predicted decrease (normalized),
    scaled up by how much the trust region was stiffened from its start (a
    small step that a stiff trust region forced is not a stationary point),
    is at most :func:`_noise`."""
    return predicted * max(1.0, w_tr / settings.trust_region.w_tr) <= _noise(cost, cost_scale, settings)


def takes_refused_step(predicted: float, merit_change: float, state: PTRState, trial: Infeasibility,
                       vc_max: float, vb_max: float, settings: Settings) -> bool:
    """Whether a step the ratio test refused is taken all the same: at the
    stopping test's own scale the ratio is rounding, not a verdict, so a step
    is taken when

    * its predicted decrease is settled (:func:`_settled`: what the stopping
      test calls no decrease left) and its merit rises by no more than the
      stopping test's noise (``predicted``, ``merit_change``: normalized), and
    * it meets its linearization (virtual control and buffers at most
      ``tol_virtual``), and
    * it brings the point closer to the feasibility tolerances than the
      reference ``state`` (:func:`_excess` of ``trial`` lower).

    Without it PTR stalls a little short of its tolerances on problems whose
    merit is flat to rounding near the solution (generated UGV scenarios)."""
    return (_settled(predicted, state.w_tr, state.cost, state.cost_scale, settings)
            and merit_change <= _noise(state.cost, state.cost_scale, settings)
            and vc_max <= settings.tol_virtual and vb_max <= settings.tol_virtual
            and _excess(trial, settings) < _excess(state.infeas, settings))


def _excess(infeas: Infeasibility, settings: Settings) -> float:
    """How far a point is from the feasibility tolerances (1 = at them)."""
    return max(infeas.defect_max / settings.tol_defect, infeas.violation_max / settings.tol_feasibility)


def _feasible(infeas: Infeasibility | None, record: IterationRecord, settings: Settings) -> bool:
    """The convergence test's feasibility part, at the reference (``infeas``) or at the record's accepted point."""
    if infeas is None:
        return (record.defect <= settings.tol_defect and record.violation <= settings.tol_feasibility
                and record.vc <= settings.tol_virtual and record.vb <= settings.tol_virtual)
    return infeas.defect_max <= settings.tol_defect and infeas.violation_max <= settings.tol_feasibility


def _nonfinite(problem: Problem, model: Model, cost: float) -> str:
    """A message naming the function that evaluated to a non-finite number, or ``""``."""
    if not np.all(np.isfinite(model.defect)) or not np.all(np.isfinite(model.dyn_coeff)):
        return f"non-finite dynamics of problem {problem.name!r} at the step's point"
    for con, at_nodes, between in zip(problem.nonconvex_constraints, model.constraints, model.interval_constraints,
                                      strict=True):
        for lin in (at_nodes, between):
            if not (np.all(np.isfinite(lin.value)) and np.all(np.isfinite(lin.coeff))):
                return f"non-finite constraint {con.name!r} at the step's point"
    for item, lin in zip(problem.nonconvex_costs, model.costs, strict=True):
        if not (np.all(np.isfinite(lin.value)) and np.all(np.isfinite(lin.coeff))):
            return f"non-finite cost {item.name!r} at the step's point"
    if not np.isfinite(cost):
        return "non-finite convex cost at the step's point"
    return ""


class _Timer:
    """Seconds spent in each named part of an iteration."""

    def __init__(self) -> None:
        self.start = time.perf_counter()
        self.parts = {"discretize": 0.0, "update": 0.0, "solve": 0.0}

    @contextmanager
    def __call__(self, part: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.parts[part] += time.perf_counter() - t0

    def split(self, solver_time: float) -> dict[str, float]:
        total = time.perf_counter() - self.start
        return {"t_discretize": self.parts["discretize"], "t_update": self.parts["update"],
                "t_solve": self.parts["solve"], "t_solver": solver_time,
                "t_other": max(total - sum(self.parts.values()), 0.0)}


def solve(problem: Problem, settings: Settings | None = None, **kwargs: object) -> Result:
    """Compile a :class:`Solver` for ``problem`` and solve it once."""
    return Solver(problem, settings).solve(**kwargs)


