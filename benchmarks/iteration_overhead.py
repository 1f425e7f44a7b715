"""Issue 14: the cost of one PTR iteration, and how much of it is Python around Clarabel.

    python -m benchmarks.iteration_overhead [--trees BEFORE AFTER] [--rounds 2] [--repeats 3]
        [--cases launch,recovery,unicycle_obstacles,brachistochrone] [--ugv /tmp/ptr_ugv.pkl]
    python -m benchmarks.iteration_overhead --worker [--profile CASE]   # one tree, this process

Cases: (a) the UAV launch sorties (29) and (b) the recovery sorties (28) of
the reference scenario, planned as ``mission.SortiePlanner`` does (the UGV
plan is solved once and pickled to ``--ugv``; the sorties' PTR solves are
recorded once and then replayed ``--repeats`` times); (c) two toy problems of
the registry with their recommended settings.

For each case: ms per PTR iteration (``Result.timings["total"]`` over the
iterations) and its split from the ``IterationRecord`` ``t_*`` fields, and
ms per ``Subproblem.solve`` call beside Clarabel's own time in it.

With ``--trees A B`` the same measurement runs in a subprocess per source
tree (``PYTHONPATH`` = the tree), alternating A, B, A, B for ``--rounds``
rounds (the machine is shared: only ratios within one run mean anything);
it prints the least of the rounds and the ratios B / A (wall and CPU time),
and whether every solve's X, U, s, p, iteration
count and per-iteration merit agree bit for bit between the trees.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

DEFAULT_CASES = "launch,recovery,unicycle_obstacles,brachistochrone"
SCENARIO = "problems/monitoring/scenarios/paper_case_study.toml"


# -- worker (one tree) ---------------------------------------------------------
class _SolveClock:
    """Wraps ``Subproblem.solve`` to count its calls and their seconds (wall
    and CPU), and Clarabel's solver object to time its setup and solve in CPU
    seconds (the machine is shared: CPU time moves less with the load)."""

    def __init__(self) -> None:
        import clarabel

        from ptr.subproblem import Subproblem

        self.reset()
        original = Subproblem.solve
        clock = self

        def timed(sub):
            t0, c0 = time.perf_counter(), time.process_time()
            sol = original(sub)
            clock.seconds += time.perf_counter() - t0
            clock.cpu += time.process_time() - c0
            clock.calls += 1
            if np.isfinite(sol.solver_time):
                clock.backend += sol.solver_time
            return sol

        Subproblem.solve = timed
        solver_class = clarabel.DefaultSolver

        class TimedClarabel:
            def __init__(self, *args) -> None:
                c0 = time.process_time()
                self._solver = solver_class(*args)
                clock.clarabel_cpu += time.process_time() - c0

            def solve(self):
                c0 = time.process_time()
                out = self._solver.solve()
                clock.clarabel_cpu += time.process_time() - c0
                return out

        clarabel.DefaultSolver = TimedClarabel
        self._restore = lambda: (setattr(Subproblem, "solve", original),
                                 setattr(clarabel, "DefaultSolver", solver_class))

    def close(self) -> None:
        """Put ``Subproblem.solve`` and Clarabel's solver back."""
        self._restore()

    def reset(self) -> None:
        self.calls, self.seconds, self.backend, self.cpu, self.clarabel_cpu = 0, 0.0, 0.0, 0.0, 0.0


def _sortie_solves(ugv_path: Path) -> dict[str, tuple]:
    """``{"launch": (solver, [(constants, guess)]), "recovery": ...}``: every
    PTR solve the reference scenario's sorties make (recorded from a real run)."""
    from problems.monitoring import mission
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import load_scenario

    scenario = load_scenario(SCENARIO)
    law = recovery_law(scenario.uav)
    if ugv_path.exists():
        with open(ugv_path, "rb") as f:
            ugv = pickle.load(f)
    else:
        ugv = mission.plan_ugv(scenario, law)
        with open(ugv_path, "wb") as f:
            pickle.dump(ugv, f)
    planner = mission.SortiePlanner(scenario, law, ugv)
    out = {}
    for name, solver in (("launch", planner.launch.solver), ("recovery", planner.recovery.solver)):
        calls: list = []
        original = solver.solve

        def record(constants=None, guess=None, _calls=calls, _original=original, **kw):
            _calls.append((constants, guess))
            return _original(constants=constants, guess=guess, **kw)

        solver.solve = record
        out[name] = (solver, calls)
    for task in mission.sortie_tasks(scenario, ugv):
        try:
            planner.plan(task)
        except mission.SortieError:
            pass
        except ValueError:
            pass
    for solver, _calls in out.values():
        del solver.solve  # back to the class's method
    return out


def _toy_solves(name: str) -> tuple:
    import ptr
    from ptr.registry import recommended_settings

    problem = ptr.get(name)()
    solver = ptr.Solver(problem, ptr.Settings(**recommended_settings(name), verbose=False))
    return solver, [(None, None)] * 5  # five solves from the default guess


def run_worker(cases: list[str], repeats: int, ugv_path: Path, save: Path | None, profile: str | None) -> dict:
    """Each case's timings (and, with ``save``, its solutions in an npz)."""
    clock = _SolveClock()
    try:
        return _measure(clock, cases, repeats, ugv_path, save, profile)
    finally:
        clock.close()


def _measure(clock: _SolveClock, cases: list[str], repeats: int, ugv_path: Path, save: Path | None,
             profile: str | None) -> dict:
    solves: dict[str, tuple] = {}
    if {"launch", "recovery"} & set(cases):
        solves.update(_sortie_solves(ugv_path))
    for case in cases:
        if case not in solves:
            solves[case] = _toy_solves(case)
    report, arrays = {}, {}
    for case in cases:
        solver, calls = solves[case]
        for constants, guess in calls:  # warm: JIT and CVXPY caches, first-solve effects
            solver.solve(constants=constants, guess=guess)
        if profile == case:
            import cProfile
            import pstats

            prof = cProfile.Profile()
            prof.enable()
            for constants, guess in calls:
                solver.solve(constants=constants, guess=guess)
            prof.disable()
            pstats.Stats(prof, stream=sys.stderr).sort_stats("cumulative").print_stats(45)
            pstats.Stats(prof, stream=sys.stderr).sort_stats("tottime").print_stats(30)
        clock.reset()
        totals = {k: 0.0 for k in ("total", "cpu", "t_discretize", "t_update", "t_solve", "t_solver", "t_other")}
        iterations = 0
        for rep in range(repeats):
            for i, (constants, guess) in enumerate(calls):
                c0 = time.process_time()
                result = solver.solve(constants=constants, guess=guess)
                totals["cpu"] += time.process_time() - c0
                iterations += result.iterations
                totals["total"] += result.timings["total"]
                for k in ("t_discretize", "t_update", "t_solve", "t_other"):
                    totals[k] += sum(getattr(r, k) for r in result.history)
                totals["t_solver"] += float(np.nansum([r.t_solver for r in result.history]))
                if rep == 0:
                    for field in ("X", "U", "s", "p"):
                        arrays[f"{case}/{i}/{field}"] = np.asarray(getattr(result, field))
                    arrays[f"{case}/{i}/iterations"] = np.array(result.iterations)
                    arrays[f"{case}/{i}/merit"] = np.array([r.merit for r in result.history])
                    arrays[f"{case}/{i}/accepted"] = np.array([r.accepted for r in result.history])
        report[case] = {
            "solves": len(calls) * repeats,
            "iterations": iterations,
            "ms_per_iteration": {k: 1e3 * v / iterations for k, v in totals.items()},
            "subproblem_calls": clock.calls,
            "ms_per_subproblem_solve": 1e3 * clock.seconds / max(clock.calls, 1),
            "ms_clarabel_per_subproblem_solve": 1e3 * clock.backend / max(clock.calls, 1),
            "cpu_ms_per_subproblem_solve": 1e3 * clock.cpu / max(clock.calls, 1),
            "cpu_ms_clarabel_per_subproblem_solve": 1e3 * clock.clarabel_cpu / max(clock.calls, 1),
            "cpu_ms_around_clarabel_per_subproblem_solve": 1e3 * (clock.cpu - clock.clarabel_cpu)
            / max(clock.calls, 1),
        }
    if save is not None:
        np.savez(save, **arrays)
    return report


# -- driver (two trees, back to back) ------------------------------------------
def _run_tree(tree: str, args: argparse.Namespace, save: Path) -> dict:
    # This file runs as a script, so the tree's ptr is the one imported (its benchmarks/ may lack it).
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--cases", args.cases,
           "--repeats", str(args.repeats), "--ugv", str(args.ugv), "--save", str(save)]
    env = {**os.environ, "PYTHONPATH": tree, "PYTHONWARNINGS": "ignore"}
    out = subprocess.run(cmd, cwd=tree, env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _identical(a: Path, b: Path) -> list[str]:
    """The keys whose arrays differ (bitwise) between two saved runs."""
    A, B = np.load(a), np.load(b)
    bad = sorted(set(A.files) ^ set(B.files))
    for key in sorted(set(A.files) & set(B.files)):
        x, y = A[key], B[key]
        if x.shape != y.shape or x.tobytes() != y.tobytes():
            bad.append(key)
    return bad


def run_driver(args: argparse.Namespace) -> None:
    before, after = (str(Path(t).resolve()) for t in args.trees)
    runs: dict[str, list[dict]] = {before: [], after: []}
    tmp = Path(args.ugv).parent
    for r in range(args.rounds):
        for label, tree in (("before", before), ("after", after)):
            runs[tree].append(_run_tree(tree, args, tmp / f"iteration_overhead_{label}.npz"))
            print(f"round {r + 1}: {label} done", file=sys.stderr)
    diff = _identical(tmp / "iteration_overhead_before.npz", tmp / "iteration_overhead_after.npz")

    def best(tree: str, case: str, *keys: str) -> float:
        """The least over the rounds (the load of a shared machine only adds time)."""
        vals = []
        for rep in runs[tree]:
            v = rep[case]
            for k in keys:
                v = v[k]
            vals.append(v)
        return min(vals)

    rows = [("ms / iteration", ("ms_per_iteration", "total")),
            ("  discretize", ("ms_per_iteration", "t_discretize")),
            ("  update", ("ms_per_iteration", "t_update")),
            ("  solve", ("ms_per_iteration", "t_solve")),
            ("    t_solver (1 solve)", ("ms_per_iteration", "t_solver")),
            ("  other", ("ms_per_iteration", "t_other")),
            ("CPU ms / iteration", ("ms_per_iteration", "cpu")),
            ("ms / Subproblem.solve", ("ms_per_subproblem_solve",)),
            ("  Clarabel solve_time", ("ms_clarabel_per_subproblem_solve",)),
            ("CPU ms / Subproblem.solve", ("cpu_ms_per_subproblem_solve",)),
            ("  Clarabel setup+solve", ("cpu_ms_clarabel_per_subproblem_solve",)),
            ("  the rest (Python)", ("cpu_ms_around_clarabel_per_subproblem_solve",))]
    summary = {"before": before, "after": after, "rounds": args.rounds, "repeats": args.repeats, "cases": {}}
    for case in args.cases.split(","):
        it_b = runs[before][0][case]["iterations"]
        it_a = runs[after][0][case]["iterations"]
        print(f"\n{case}: {runs[before][0][case]['solves']} solves, iterations {it_b} before, {it_a} after")
        print(f"{'(least of the rounds)':26s}{'before':>10s}{'after':>10s}{'after/before':>14s}")
        summary["cases"][case] = {}
        for label, keys in rows:
            b, a = best(before, case, *keys), best(after, case, *keys)
            print(f"{label:26s}{b:10.2f}{a:10.2f}{a / b if b else float('nan'):14.2f}")
            summary["cases"][case][label.strip()] = {"before": b, "after": a}
    print("\nbit-identical X, U, s, p, iterations, merit history:", "yes" if not diff else f"NO: {diff[:10]}")
    summary["identical"] = not diff
    summary["differences"] = diff
    if args.out:
        from benchmarks._results import write_results

        write_results(Path(args.out), json.dumps(summary, indent=1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default=DEFAULT_CASES)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--ugv", type=Path, default=Path("/tmp/ptr_ugv.pkl"),
                        help="pickle of the reference UGV plan (made on first use)")
    parser.add_argument("--trees", nargs=2, metavar=("BEFORE", "AFTER"))
    parser.add_argument("--worker", action="store_true", help="measure this process's ptr only")
    parser.add_argument("--save", type=Path, help="worker: the solutions, to compare (npz)")
    parser.add_argument("--profile", help="worker: cProfile one replay of this case to stderr")
    parser.add_argument("--out", help="driver: the summary as JSON")
    args = parser.parse_args()
    if args.worker or not args.trees:
        import warnings

        warnings.filterwarnings("ignore")
        report = run_worker(args.cases.split(","), args.repeats, args.ugv, args.save, args.profile)
        print(json.dumps(report))
    else:
        run_driver(args)


if __name__ == "__main__":
    main()
