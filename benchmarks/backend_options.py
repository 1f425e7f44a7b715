"""UGV plans (26) with ptr's backend options and with others, alternately in one process.

    python -m benchmarks.backend_options [--against JSON] [--seeds 1022 1024 ...] [--rounds 1]

For the reference scenario and the broad generated scenarios of ``--seeds``
(``generate.random_scenario(seed, style="broad")``), each plan is solved by
``plan_ugv`` with ``UGV_SETTINGS`` (Clarabel's iterative refinement on
demand, ``Settings.refinement_on_demand``) and with
``solver_options`` set to ``--against`` (default: the refinement always on,
Clarabel's own default), one after the other, ``--rounds`` times. Per plan
and variant: the status, the PTR iterations, T_f, the subproblems that did not
end optimal, Clarabel's solves and interior-point iterations and its CPU
seconds (``time.process_time`` around each Clarabel call: Clarabel runs in
this thread), and the solve's wall seconds (compilation excluded). The
machine is shared: read the CPU ratios within a round, not the seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from contextlib import contextmanager

DEFAULT_SEEDS = (1022, 1024, 1026, 1027, 1030, 1031, 1032, 1033)
FORMER = {"iterative_refinement_enable": True}


@contextmanager
def clarabel_meter():
    """Count Clarabel's interior-point iterations and CPU seconds while active."""
    import clarabel

    tally = {"iterations": 0, "cpu_s": 0.0, "solves": 0}
    original = clarabel.DefaultSolver

    class Metered:
        def __init__(self, *args):
            self._solver = original(*args)

        def solve(self):
            t0 = time.process_time()
            sol = self._solver.solve()
            tally["cpu_s"] += time.process_time() - t0
            tally["iterations"] += sol.iterations
            tally["solves"] += 1
            return sol

    clarabel.DefaultSolver = Metered
    try:
        yield tally
    finally:
        clarabel.DefaultSolver = original


def scenario(name: str):
    """The reference (``ref``) or a broad generated scenario by seed."""
    from problems.monitoring.generate import random_scenario
    from problems.monitoring.scenario import load_scenario

    if name == "ref":
        from pathlib import Path

        root = Path(__file__).resolve().parent.parent
        return load_scenario(root / "problems/monitoring/scenarios/paper_case_study.toml")
    return random_scenario(int(name), style="broad")[0]


def plan(name: str, options: dict | None) -> dict:
    """One UGV plan of ``name`` with ``solver_options = options`` (None: ptr's defaults)."""
    from problems.monitoring.mission import plan_ugv
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.ugv import UGV_SETTINGS

    sc = scenario(name)
    settings = UGV_SETTINGS if options is None else dataclasses.replace(UGV_SETTINGS, solver_options=options)
    with clarabel_meter() as tally:
        ugv = plan_ugv(sc, recovery_law(sc.uav), settings=settings)
    r = ugv.result
    return {"scenario": name, "variant": "UGV_SETTINGS" if options is None else json.dumps(options),
            "status": r.status.name.lower(), "iterations": r.iterations, "T_f": float(ugv.t[-1]),
            "clarabel_iterations": tally["iterations"], "clarabel_solves": tally["solves"],
            "clarabel_cpu_s": tally["cpu_s"], "solve_s": r.timings["total"],
            "inexact": sum(h.subproblem.name != "OPTIMAL" for h in r.history)}


def main() -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--against", type=json.loads, default=FORMER, metavar="JSON")
    parser.add_argument("--seeds", nargs="*", type=int, default=list(DEFAULT_SEEDS))
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    print("| scenario | variant | status | iterations | T_f [s] | not optimal | Clarabel solves / IPM iterations | "
          "Clarabel CPU [s] | solve wall [s] |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for _ in range(args.rounds):
        for name in ["ref", *map(str, args.seeds)]:
            for options in (None, args.against):
                row = plan(name, options)
                print(f"| {row['scenario']} | {row['variant']} | {row['status']} | {row['iterations']} | "
                      f"{row['T_f']:.3f} | {row['inexact']} | {row['clarabel_solves']} / "
                      f"{row['clarabel_iterations']} | "
                      f"{row['clarabel_cpu_s']:.2f} | {row['solve_s']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
