"""The start-up of the UGV solver (issue 14): building ``ptr.Solver`` for problem (26).

    PYTHONPATH=<tree> python -m benchmarks.startup [SCENARIO.toml] [--repeats 2] [--solve] [--json OUT.json]

Builds the UGV problem of ``SCENARIO`` (the reference, ``paper_case_study.toml``,
by default) as ``mission.plan_ugv`` does, then ``ptr.Solver(problem,
UGV_SETTINGS)`` ``--repeats`` times in this process (the first build also fills
JAX's persistent compilation cache; run the script twice and read the second
run for a warm cache), and reports per build, in seconds:

- ``model_trace``: tracing the jitted model (discretization and
  linearizations, ``ptr.linearize.make_model``) to its jaxpr,
  ``model_lower``: lowering that to StableHLO, ``model_compile``: its XLA
  compilation (served by the persistent cache when warm);
- ``curvature_trace`` / ``curvature_lower`` / ``curvature_compile``: the same
  for the Hessian of the Lagrangian (``ptr.curvature.make_lagrangian_hessian``);
- ``jit`` and ``cvxpy``: ``solver.compile_times`` (everything before the
  subproblem, and the CVXPY build);
- ``total``: the whole ``ptr.Solver(...)``;
- ``path_traces``: how many times the UGV's path integration
  (``keep_out.path_points``, shared by the keep-outs and the rendezvous-path
  constraints) was traced in the build (its Python calls on JAX tracers), and
  ``path_eager``: how many times it ran outside a trace (the constraints'
  output sizes, evaluated once each; and abstract evaluations).

``--solve`` then solves with the last solver and prints T_f and the iterations.
The timings are wall-clock on a shared machine: compare two trees by ratios from
back-to-back runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

#: The reference scenario.
REFERENCE = Path(__file__).resolve().parents[1] / "problems" / "monitoring" / "scenarios" / "paper_case_study.toml"


class _Timed:
    """A jitted function whose ``lower`` and the ``compile`` of what it returns are timed into ``log``."""

    def __init__(self, jitted: Any, name: str, log: dict[str, float]) -> None:
        self._jitted, self._name, self._log = jitted, name, log

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._jitted(*args, **kwargs)

    def lower(self, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        traced = self._jitted.trace(*args, **kwargs)
        t1 = time.perf_counter()
        lowered = traced.lower()
        self._log[f"{self._name}_trace"] = t1 - t0
        self._log[f"{self._name}_lower"] = time.perf_counter() - t1
        outer = self

        class _Lowered:
            def compile(self) -> Any:
                t1 = time.perf_counter()
                compiled = lowered.compile()
                outer._log[f"{outer._name}_compile"] = time.perf_counter() - t1
                return compiled

        return _Lowered()


def build_problem(scenario_path: Path):
    """The UGV problem of ``scenario_path``, as ``mission.plan_ugv`` builds it."""
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import load_scenario
    from problems.monitoring.ugv import ugv_problem, window_layout

    scenario = load_scenario(scenario_path)
    law = recovery_law(scenario.uav)
    return ugv_problem(scenario, law, window_layout(scenario, law))


def time_build(problem) -> tuple[Any, dict[str, float]]:
    """``ptr.Solver(problem, UGV_SETTINGS)`` with its parts timed (module docstring)."""
    import jax

    import ptr
    import ptr.solver as solver_module
    from problems.monitoring import keep_out, rendezvous_path
    from problems.monitoring.ugv import UGV_SETTINGS

    log: dict[str, float] = {}
    calls = {"path_traces": 0, "path_eager": 0}
    originals = (solver_module.make_model, solver_module.make_lagrangian_hessian, keep_out.path_points)

    def counted_path_points(*args: Any, **kwargs: Any) -> Any:
        traced = any(isinstance(a, jax.core.Tracer) for a in jax.tree_util.tree_leaves(args))
        calls["path_traces" if traced else "path_eager"] += 1
        return originals[2](*args, **kwargs)

    solver_module.make_model = lambda *a, **k: _Timed(originals[0](*a, **k), "model", log)
    solver_module.make_lagrangian_hessian = lambda *a, **k: _Timed(originals[1](*a, **k), "curvature", log)
    keep_out.path_points = rendezvous_path.path_points = counted_path_points
    try:
        t0 = time.perf_counter()
        solver = ptr.Solver(problem, UGV_SETTINGS)
        log["total"] = time.perf_counter() - t0
    finally:
        solver_module.make_model, solver_module.make_lagrangian_hessian = originals[:2]
        keep_out.path_points = rendezvous_path.path_points = originals[2]
    log.update(solver.compile_times)
    log.update(calls)
    return solver, log


COLUMNS = ("model_trace", "model_lower", "model_compile", "curvature_trace", "curvature_lower", "curvature_compile",
           "jit", "cvxpy", "total", "path_traces", "path_eager")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", nargs="?", type=Path, default=REFERENCE)
    ap.add_argument("--repeats", type=int, default=2, help="builds in this process (default 2)")
    ap.add_argument("--solve", action="store_true", help="solve with the last solver: T_f and iterations")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    if not args.scenario.is_file():
        print(f"startup: no scenario file {args.scenario}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    problem = build_problem(args.scenario)
    print(f"problem built in {time.perf_counter() - t0:.2f} s ({len(problem.nonconvex_constraints)} non-convex "
          f"constraints)")
    print("build " + " ".join(COLUMNS))
    rows, solver = [], None
    for i in range(args.repeats):
        solver, log = time_build(problem)
        rows.append(log)
        print(f"{i:5d} " + " ".join(f"{log[c]:{len(c)}d}" if c.startswith("path")
                                     else f"{log.get(c, float('nan')):{len(c)}.2f}" for c in COLUMNS))
    out: dict[str, Any] = {"scenario": str(args.scenario), "builds": rows}
    if args.solve and solver is not None:
        t1 = time.perf_counter()
        result = solver.solve()
        out["solve"] = {"status": str(result.status), "iterations": int(result.iterations),
                        "T_f": float(result.t[-1] - result.t[0]), "seconds": time.perf_counter() - t1}
        print(f"solve: {result.status}, {result.iterations} iterations, T_f = {out['solve']['T_f']!r} s, "
              f"{out['solve']['seconds']:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
