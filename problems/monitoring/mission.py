"""The mission pipeline: Algorithm 1, steps 1-4.

    law  = recovery_law(uav)                          # step 1: K, P_c, P_e, T_rec (Sec. III)
    ugv  = plan_ugv(scenario, law)                    # step 2: problem (26)
    for each cluster, in visiting order:              # steps 3-4
        for each target j of the cluster (UAV i = j's index in the cluster):
            recovery: linear law (27), then optimized (28), ending at t_r = t_2
            launch (29): t_l in [UAV i's previous t_r (or T0), t~_e]

UAVs are reused cluster after cluster: target number ``i`` of a cluster is
served by UAV ``i``, so a UAV's launch never starts before its previous
recovery ends. Monitoring time ``t_e - t_b`` is reported for the optimized
plan and for the linear-law plan (departure at ``t_r - T_rec``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import multiprocessing as mp
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

import ptr
from problems.monitoring.bicycle import integrate_interval
from problems.monitoring.launch import LaunchPlan, LaunchPlanner
from problems.monitoring.reachable import RecoveryLaw, recovery_law
from problems.monitoring.recovery import RecoveryPlan, RecoveryPlanner
from problems.monitoring.scenario import Scenario
from problems.monitoring.ugv import UGV_SETTINGS, WindowLayout, ugv_problem, window_layout

if TYPE_CHECKING:
    from problems.monitoring.cluster_plan import ClusterChoice


@dataclass(frozen=True)
class UgvPlan:
    """The UGV's plan (26): node times ``t[N+1]``, states ``X[N+1, 4]``, FOH
    inputs ``U[N+1, 2]``, the windows ``(k1, k2)`` per cluster, the return
    budgets ``gamma[N_m]`` (absolute, per target), and the PTR result."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    windows: tuple[tuple[int, int], ...]
    gamma: np.ndarray
    result: ptr.Result
    compile_s: float
    wheelbase: float
    attempts: tuple[ptr.Result, ...] = ()

    @property
    def iterations(self) -> int:
        """PTR iterations over every attempt."""
        return sum(r.iterations for r in self.attempts) if self.attempts else self.result.iterations

    @property
    def solve_s(self) -> float:
        """Seconds of PTR over every attempt (compilation excluded)."""
        runs = self.attempts or (self.result,)
        return float(sum(r.timings.get("total", 0.0) for r in runs))

    def track(self, t_lo: float, t_hi: float, samples: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times ``[M]``, positions ``[M, 2]`` and velocities ``[M, 2]`` of the
        UGV at ``M = samples`` times spanning ``[t_lo, t_hi]``, integrated from
        the plan's nodes, for a cubic Hermite interpolant (the launch's UGV
        state, (29c)).

        The times are the plan's node times inside the span (where the
        acceleration and steering rate jump: a Hermite cubic across them errs
        by up to 0.5 m/s) and, between them, half evenly in time and half
        evenly in the velocity vector's variation (sharp turns get more). On
        generated scenarios this interpolates the UGV to millimetres and
        millimetres per second with 200 samples, where 200 evenly spaced
        times missed by up to 6.7 m and 1.7 m/s."""
        t_lo, t_hi = float(t_lo), float(t_hi)
        nodes = self.t[(self.t > t_lo + 1e-6) & (self.t < t_hi - 1e-6)]
        if nodes.size > samples // 2:  # a very fine mesh: keep every k-th node
            nodes = nodes[:: -(-nodes.size // (samples // 2))]
        fine = np.linspace(t_lo, t_hi, max(20 * samples, 2000))
        V = self._velocities(self.states_at(fine))
        variation = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(V, axis=0), axis=1))])
        measure = 0.5 * (fine - t_lo) / max(t_hi - t_lo, 1e-12)
        if variation[-1] > 0:
            measure = measure + 0.5 * variation / variation[-1]
        free = np.interp(np.linspace(0.0, measure[-1], samples - nodes.size), measure, fine)
        if nodes.size:  # no free point within 0.05 s of a node
            near = np.min(np.abs(free[:, None] - nodes[None, :]), axis=1) <= 0.05
            near[[0, -1]] = False
            free = free[~near]
        times = np.sort(np.concatenate([free, nodes]))
        while times.size < samples:  # top up the widest gaps
            i = int(np.argmax(np.diff(times)))
            times = np.insert(times, i + 1, 0.5 * (times[i] + times[i + 1]))
        states = self.states_at(times)
        return times, states[:, :2], self._velocities(states)

    @staticmethod
    def _velocities(states: np.ndarray) -> np.ndarray:
        return np.column_stack([states[:, 3] * np.cos(states[:, 2]), states[:, 3] * np.sin(states[:, 2])])

    @functools.cached_property
    def _interval_solutions(self) -> dict:
        return {}

    def states_at(self, times: np.ndarray) -> np.ndarray:
        """UGV states ``[M, 4]`` at ``times``: (18) integrated over each interval
        from its start node with the held inputs (as the plan's checker does;
        each interval's dense solution is kept for later calls)."""
        times = np.asarray(times, float)
        out = np.empty((times.size, 4))
        k_of = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.t) - 2)
        cache = self._interval_solutions
        for k in np.unique(k_of):
            sel = k_of == k
            if k not in cache:
                cache[k] = integrate_interval(self.t, self.X, self.U, int(k), self.wheelbase)
            out[sel] = cache[k](times[sel]).T
        return out


def plan_ugv(
    scenario: Scenario,
    law: RecoveryLaw,
    *,
    between_nodes: int | None = None,
    verbose: bool = False,
    settings: ptr.Settings | None = None,
    layout: WindowLayout | None = None,
    guess: str = "driven",
    obstacles: str = "keep_out",
    rendezvous: str = "chords",
    final_heading: str = "modulo",
) -> UgvPlan:
    """Step 2 of Algorithm 1: solve (26) for ``scenario`` (``guess``, ``obstacles``, ``rendezvous``,
    ``final_heading``: see :func:`ugv.ugv_problem`)."""
    layout = layout or window_layout(scenario, law)
    kwargs = {} if between_nodes is None else {"between_nodes": between_nodes}
    problem = ugv_problem(scenario, law, layout, guess=guess, obstacles=obstacles, rendezvous=rendezvous,
                          final_heading=final_heading, **kwargs)
    settings = settings or UGV_SETTINGS
    if verbose != settings.verbose:
        settings = dataclasses.replace(settings, verbose=verbose)
    t0 = time.perf_counter()
    solver = ptr.Solver(problem, settings)
    compile_s = time.perf_counter() - t0
    result = solver.solve()
    attempts = (result,)
    gamma = return_budgets(scenario, law, result.X, layout.windows, np.asarray(result.p, float))
    # (a, delta): the turn bound mu (keep_out.TURN_BOUND) is the transcription's, not the plan's
    return UgvPlan(result.t, result.X, result.U[:, :2], layout.windows, gamma, result, compile_s,
                   scenario.ugv_wheelbase, tuple(attempts))


def return_budgets(
    scenario: Scenario, law: RecoveryLaw, X: np.ndarray, windows: tuple[tuple[int, int], ...], p: np.ndarray
) -> np.ndarray:
    """The return budgets gamma_e^(j) [J] of (26): ``p * gamma_max``, each
    raised to the largest level ``(x_g - p_m)' P_e (x_g - p_m)`` (13) its
    window nodes reach. The solver meets the nodes' (25) only to its
    tolerance (about 1e-8 of gamma_max, a relative 1e-6 of a small gamma);
    raising gamma by that much puts every window node inside R_K(p_m, gamma)
    exactly, as the recovery (27) needs."""
    gamma = np.asarray(p, float) * scenario.uav.gamma_max
    Pe = law.P_e[:2, :2]
    for cluster, (k1, k2) in zip(scenario.clusters, windows, strict=True):
        d = X[k1 : k2 + 1, None, :2] - cluster.targets[None, :, :]
        level = np.einsum("kji,il,kjl->kj", d, Pe, d).max(axis=0)
        ids = np.asarray(cluster.target_ids)
        gamma[ids] = np.minimum(np.maximum(gamma[ids], level), scenario.uav.gamma_max)
    return gamma


@dataclass(frozen=True)
class Sortie:
    """One target's sortie: UAV ``uav`` launched at ``t_l``, arriving at
    ``t_b``, leaving at ``t_e`` and recovered at ``t_r``; ``monitoring`` =
    t_e - t_b; ``monitoring_linear``: the same with the linear law (27)."""

    uav: int
    target: int
    cluster: int
    gamma: float
    launch: LaunchPlan
    recovery: RecoveryPlan
    monitoring: float
    monitoring_linear: float
    solve_s: float


#: The plan format's ``status`` for the PTR outcomes it names; any other is ``failed``.
PLAN_STATUS = {
    ptr.Status.CONVERGED: "converged",
    ptr.Status.MAX_ITERATIONS: "max_iterations",
    ptr.Status.SUBPROBLEM_INFEASIBLE: "infeasible",
}


@dataclass(frozen=True)
class Mission:
    """A whole plan: the scenario, the reachable set, the UGV plan, sorties."""

    scenario: Scenario
    law: RecoveryLaw
    ugv: UgvPlan
    sorties: tuple[Sortie, ...]
    timings: dict[str, float] = field(default_factory=dict)
    #: How the clusters were chosen (the plan file's extra key ``clustering``):
    #: ``{"source": "given", ...}`` or the computed record of
    #: :meth:`problems.monitoring.cluster_plan.ClusterChoice.record`.
    clustering: dict = field(default_factory=dict)

    @property
    def status(self) -> str:
        """The plan file's ``status``: the UGV problem's outcome in the plan
        format's four values (``converged``, ``max_iterations``,
        ``infeasible``, ``failed``; every other PTR outcome is ``failed``).
        :attr:`status_detail` keeps which one."""
        return PLAN_STATUS.get(self.ugv.result.status, "failed")

    @property
    def status_detail(self) -> str:
        """The UGV problem's own outcome, ``ptr.Status.label`` (``stalled``,
        ``subproblem_unbounded``, ``subproblem_failed``, ...): the plan file's
        ``status_detail``."""
        return self.ugv.result.status.label


@dataclass(frozen=True)
class SortieTask:
    """What one target's sortie needs from the UGV plan: UAV ``uav`` (the
    target's place in its cluster) serves target ``target`` of cluster
    ``cluster`` at ``p_m``, to be recovered at ``p_r`` (the UGV's position at
    the window's end ``t_r``) within ``gamma``, launched no earlier than
    ``t_lo`` (when it is back on the UGV from its previous sortie)."""

    uav: int
    target: int
    cluster: int
    p_m: np.ndarray
    p_r: np.ndarray
    t_r: float
    gamma: float
    t_lo: float


def sortie_tasks(scenario: Scenario, ugv: UgvPlan) -> list[SortieTask]:
    """Every target's :class:`SortieTask`, in visiting order. Each depends on
    the UGV plan only (a UAV is back on the UGV at the end of its previous
    cluster's window), so the sorties are independent of each other."""
    free_at = np.full(scenario.uav_count, scenario.T0)  # when each UAV is back on the UGV
    tasks = []
    for cluster, (_, k2) in zip(scenario.clusters, ugv.windows, strict=True):
        t_r = float(ugv.t[k2])
        for i, (j, p_m) in enumerate(zip(cluster.target_ids, cluster.targets, strict=True)):
            tasks.append(SortieTask(i, j, cluster.index, np.asarray(p_m, float), ugv.X[k2, :2].copy(), t_r,
                                    float(ugv.gamma[j]), float(free_at[i])))
            free_at[i] = t_r
    return tasks


def recovery_planner(scenario: Scenario, law: RecoveryLaw) -> RecoveryPlanner:
    """The compiled recovery solver (28) of a mission (it does not depend on the UGV plan)."""
    w_tr, w_er = scenario.recovery_weights
    return RecoveryPlanner(law, w_time=w_tr, w_energy=w_er)


class SortiePlanner:
    """Steps 3-4 of Algorithm 1 for one target at a time: the compiled
    recovery (28) and launch (29) solvers of one mission, built once
    (``recovery``: an already built :func:`recovery_planner` to reuse; ``launch``: an already built launch
    solver whose horizon covers the UGV plan, e.g. an online re-plan's)."""

    def __init__(self, scenario: Scenario, law: RecoveryLaw, ugv: UgvPlan,
                 recovery: RecoveryPlanner | None = None, launch: LaunchPlanner | None = None) -> None:
        w_tl, w_el = scenario.launch_weights
        self.law, self.ugv = law, ugv
        self.recovery = recovery or recovery_planner(scenario, law)
        self.launch = launch or LaunchPlanner(scenario.uav, horizon=float(ugv.t[-1]) + 1.0, w_time=w_tl,
                                              w_energy=w_el)

    def plan(self, task: SortieTask) -> Sortie:
        """The recovery, then the launch toward it, of ``task``."""
        t_start = time.perf_counter()
        ugv, launch = self.ugv, self.launch
        rec = self.recovery.plan(task.p_m, task.p_r, task.t_r, task.gamma)
        track = ugv.track(task.t_lo, rec.t_e, launch.samples)
        lau = launch.plan(task.p_m, *track, task.t_lo, rec.t_e, task.gamma)
        t_e_lin = task.t_r - self.law.T_rec
        if lau.t_b <= t_e_lin:
            monitoring_linear = t_e_lin - lau.t_b
        else:  # the linear-law plan leaves earlier: launch for it alone
            lin = launch.plan(task.p_m, *ugv.track(task.t_lo, t_e_lin, launch.samples), task.t_lo, t_e_lin,
                              task.gamma)
            monitoring_linear = t_e_lin - lin.t_b
        return Sortie(task.uav, task.target, task.cluster, task.gamma, lau, rec, rec.t_e - lau.t_b,
                      monitoring_linear, time.perf_counter() - t_start)


class SortieError(RuntimeError):
    """A target's sortie cannot be planned (no feasible launch, no energy
    left for it, ...): the message names the target, its cluster and UAV."""


def _named(task: SortieTask, err: ValueError) -> SortieError:
    return SortieError(f"target {task.target} (cluster {task.cluster}, UAV {task.uav}): {err}")


@dataclass
class _Worker:
    """A sortie process's state: its mission, the recovery solver built at
    start-up, and the planner of the UGV plan it last saw (by token)."""

    scenario: Scenario
    law: RecoveryLaw
    recovery: RecoveryPlanner
    token: int = -1
    planner: SortiePlanner | None = None


#: The worker process's state (:func:`_start_worker`).
_WORKER: _Worker | None = None


def _start_worker(scenario: Scenario, law: RecoveryLaw) -> None:
    global _WORKER
    _WORKER = _Worker(scenario, law, recovery_planner(scenario, law))


def _started() -> int:
    """A no-op task: the process is up and its recovery solver built."""
    return mp.current_process().pid or 0


def _plan_in_worker(token: int, ugv: UgvPlan, task: SortieTask) -> Sortie:
    w = _WORKER
    assert w is not None, "the worker was not started"
    if w.planner is None or w.token != token:  # a new UGV plan: its launch solver (horizon T_f)
        w.planner, w.token = SortiePlanner(w.scenario, w.law, ugv, recovery=w.recovery), token
    return w.planner.plan(task)


class SortiePool:
    """Processes for the sorties of one mission, started before its UGV plan.

    Each process imports ptr and builds the recovery solver (28) at once, so
    that this start-up runs while the UGV problem is solved; the launch
    solver (29), whose launch times span the UGV's ``[T0, T_f]``, is built by
    the first sortie a process plans for a given UGV plan. Use as a context
    manager (the processes end with it)."""

    def __init__(self, scenario: Scenario, law: RecoveryLaw, workers: int) -> None:
        self._tokens = 0
        # "spawn": JAX's threads do not survive a fork.
        self.executor = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                            initializer=_start_worker, initargs=(scenario, law))
        for _ in range(workers):  # start them now (processes are spawned on demand)
            self.executor.submit(_started)

    def plan(self, ugv: UgvPlan, tasks: list[SortieTask], on_sortie: Callable[[Sortie], None] | None = None,
             ) -> tuple[Sortie, ...]:
        """Every task's sortie, in order (:func:`plan_sorties`)."""
        self._tokens += 1
        futures = [(task, self.executor.submit(_plan_in_worker, self._tokens, ugv, task)) for task in tasks]
        sorties = []
        for task, future in futures:
            try:
                sorties.append(future.result())
            except ValueError as err:
                for _, f in futures:
                    f.cancel()
                raise _named(task, err) from None
            if on_sortie is not None:
                on_sortie(sorties[-1])
        return tuple(sorties)

    def __enter__(self) -> SortiePool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


def sortie_workers(requested: int, tasks: int) -> int:
    """Processes for ``tasks`` sorties: at most ``requested``, one per task,
    and 1 inside a daemonic process (a Dask worker of a sweep), which may
    not start processes of its own."""
    if mp.current_process().daemon:
        return 1
    return max(1, min(int(requested), tasks))


def plan_sorties(
    scenario: Scenario,
    law: RecoveryLaw,
    ugv: UgvPlan,
    on_sortie: Callable[[Sortie], None] | None = None,
    workers: int = 1,
    pool: SortiePool | None = None,
) -> tuple[Sortie, ...]:
    """Steps 3-4 of Algorithm 1 for every target: recovery, then launch.

    The sorties are independent given the UGV plan (:func:`sortie_tasks`):
    with ``workers > 1`` they are solved on that many processes (each builds
    its own solvers once), with the same results as one after another;
    ``pool``: processes already started (:class:`SortiePool`; ``workers`` is
    then ignored). ``on_sortie`` sees them in visiting order either way. A
    sortie that cannot be planned raises :class:`SortieError` naming its target."""
    tasks = sortie_tasks(scenario, ugv)
    if pool is not None:
        return pool.plan(ugv, tasks, on_sortie)
    workers = sortie_workers(workers, len(tasks))
    sorties = []
    if workers == 1:
        planner = SortiePlanner(scenario, law, ugv)
        for task in tasks:
            try:
                sorties.append(planner.plan(task))
            except ValueError as err:
                raise _named(task, err) from None
            if on_sortie is not None:
                on_sortie(sorties[-1])
        return tuple(sorties)
    with SortiePool(scenario, law, workers) as started:
        return started.plan(ugv, tasks, on_sortie)


def _best_of_orders(
    choice: ClusterChoice, law: RecoveryLaw, orders: int, verbose: bool, between_nodes: int | None
) -> tuple[Scenario, WindowLayout, dict, UgvPlan]:
    """The UGV plan (26) of each candidate order; the lowest T_f among the
    converged ones (else the first order's), with every try in the record."""
    from problems.monitoring.cluster_plan import choose_clusters
    from problems.monitoring.ordering import candidate_orders

    pending = dataclasses.replace(choice.scenario, clusters=(), clustering="pending")
    tried, best = [], None
    for order in candidate_orders(pending, choice.clustering.rendezvous, orders):
        alt = choose_clusters(pending, law, clustering=choice.clustering, order=order)
        ugv = plan_ugv(alt.scenario, law, verbose=verbose, between_nodes=between_nodes, layout=alt.layout)
        converged = ugv.result.status == ptr.Status.CONVERGED
        tried.append({"order": list(order), "route_length_m": alt.ordering.length, "T_f": float(ugv.t[-1]),
                      "status": ugv.result.status.label, "ugv_s": ugv.solve_s + ugv.compile_s})
        key = (not converged, float(ugv.t[-1]))
        if best is None or key < best[0]:
            best = (key, alt, ugv)
    _, alt, ugv = best
    record = {**alt.record(), "orders_tried": tried}
    return alt.scenario, alt.layout, record, ugv


def given_clustering(scenario: Scenario) -> dict:
    """The plan file's ``clustering`` record for clusters the scenario gives."""
    return {"source": "given", "clusters": [list(c.target_ids) for c in scenario.clusters],
            "order": list(range(len(scenario.clusters)))}


def plan_mission(
    scenario: Scenario,
    *,
    verbose: bool = False,
    on_sortie: Callable[[Sortie], None] | None = None,
    between_nodes: int | None = None,
    cluster: str | None = None,
    on_clusters: Callable[[Scenario, dict], None] | None = None,
    choice: ClusterChoice | None = None,
    orders: int = 1,
    workers: int = 1,
) -> Mission:
    """Algorithm 1, steps 1-4, for a validated scenario.

    ``cluster``: ``"given"`` (the scenario's clusters, in its order) or
    ``"auto"`` (the planner forms them and their order from the targets,
    :func:`problems.monitoring.cluster_plan.choose_clusters`; raises
    ``ScenarioError`` when ``planner.intervals`` cannot hold them). Default:
    ``"auto"`` for a ``[[targets]]`` scenario, else ``"given"``.
    ``on_clusters(scenario, record)`` is called once they are known.
    ``choice``: clusters, order and windows already chosen (``cluster`` is then ``"auto"``).
    ``orders``: with computed clusters, solve the UGV problem (26) for this
    many candidate orders (:func:`problems.monitoring.ordering.candidate_orders`:
    the shortest routes, and the nearest-neighbour order) and keep the
    lowest T_f among the converged ones; each costs one more UGV solve.
    Default 1: the shortest route's order only.
    ``workers``: processes for the sorties (:func:`plan_sorties`)."""
    cluster = "auto" if choice is not None else cluster or ("auto" if scenario.clustering == "pending" else "given")
    if cluster not in ("given", "auto"):
        raise ValueError(f"plan_mission: cluster must be 'given' or 'auto', not {cluster!r}")
    if cluster == "given" and scenario.clustering == "pending":
        raise ValueError("plan_mission: the scenario gives targets, not clusters: use cluster='auto'")
    t0 = time.perf_counter()
    law = recovery_law(scenario.uav)
    t1 = time.perf_counter()
    layout = None
    if cluster == "auto":
        from problems.monitoring.cluster_plan import choose_clusters

        choice = choice or choose_clusters(scenario, law)
        scenario, layout, record = choice.scenario, choice.layout, choice.record()
    else:
        record = given_clustering(scenario)
    if on_clusters is not None:
        on_clusters(scenario, record)
    t_c = time.perf_counter()
    workers = sortie_workers(workers, sum(len(c.targets) for c in scenario.clusters))
    with contextlib.ExitStack() as stack:
        # The sortie processes start now and build their recovery solvers while the UGV plan runs.
        pool = stack.enter_context(SortiePool(scenario, law, workers)) if workers > 1 else None
        if cluster == "auto" and orders > 1:
            scenario, layout, record, ugv = _best_of_orders(choice, law, orders, verbose, between_nodes)
        else:
            ugv = plan_ugv(scenario, law, verbose=verbose, between_nodes=between_nodes, layout=layout)
        t2 = time.perf_counter()
        sorties = plan_sorties(scenario, law, ugv, on_sortie, pool=pool)
    t3 = time.perf_counter()
    timings = {"reachable_set_s": t1 - t0, "clustering_s": t_c - t1, "ugv_s": t2 - t_c, "sorties_s": t3 - t2,
               "total_s": t3 - t0}
    return Mission(scenario, law, ugv, sorties, timings, record)
