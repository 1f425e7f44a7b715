"""The ``ptr-mission`` command.

    ptr-mission plan  [SCENARIO] [--out DIR] [--cluster given|auto] [--orders K] [--node-only] [--quiet] [--workers W]
    ptr-mission check SCENARIO PLAN
    ptr-mission simulate SCENARIO PLAN [--runs N] [--seed S] [--out DIR] [--record-run R] [--disturbance FILE]
                                       [--ugv-... X] [--replan [uav|ugv|both]] [--replan-... X]
                                       [--replan-ugv-... X]
    ptr-mission sweep [--count N] [--seed S] [--style broad|reference] [--scheduler ADDRESS] [--workers W] [--out DIR]
    ptr-mission view PLAN [--scenario SCENARIO] [--out FILE] [--run RUN_JSON]

``plan`` runs Algorithm 1 (steps 1-4) on SCENARIO (default: the shipped
reference scenario), shows the UGV's PTR iteration table and one line per
sortie, then writes DIR/plan.json (format ``ptr-mission-plan/1``), the
figures, DIR/mission.html (the viewer) and DIR/report.md, all staged in a
hidden folder and moved into place together once written (a failed or killed
run leaves the previous outputs untouched). It ends with the independent check
of the plan it wrote. ``--cluster auto`` (the default for a scenario that
lists ``[[targets]]`` instead of ``[[clusters]]``, format
``ptr-mission-scenario/2``) lets the planner form the clusters and their
visiting order (:mod:`problems.monitoring.cluster_plan`); on a scenario with
clusters it re-clusters their targets (their windows, if fixed, are dropped).
``--cluster given`` keeps the scenario's clusters (an error for a
``[[targets]]`` scenario). ``--orders K`` (computed clusters only) solves
the UGV problem for K candidate orders and keeps the lowest T_f. plan.json records which in its ``clustering`` key.
The sorties, independent once the UGV is planned, are solved on
``--workers`` processes (default: 2, or 1 on a one-core machine), with the
same results as on one.

Exit status of ``plan``: 0 planned (converged and the check passed); 1 solved
but not converged, infeasible, or failing the check (plan.json is still
written, with its status), or a target left no feasible sortie (one message
naming it; nothing is written); 2 bad input (nothing is written).
Exit status of ``check``: 0 everything holds, 1 violations, 2 unreadable input.
``simulate`` executes the plan (Algorithm 1 steps 5-14) ``--runs`` times with
an unknown monitoring energy draw (and, with ``--ugv-...`` options, a disturbed
UGV; with ``--replan`` or ``--replan uav``, online re-planning of the UAVs' recoveries toward it; with
``--replan ugv``, online re-planning of the rest of the UGV plan when it falls behind, its sorties still to
come re-planned on the new track; ``--replan both``, the two);
exit 0 when no UAV misses its recovery or exceeds E_max, 1 otherwise, 2 for
unreadable input. With ``--out DIR`` it also writes the run record of run ``--record-run``
(``DIR/run.json``, format ``ptr-mission-run/1``, :mod:`problems.monitoring.run_record`), its report section
``DIR/simulation.md`` and the viewer over it ``DIR/simulation.html``, moved into place together.
``sweep`` plans and checks ``--count`` random scenarios (seeds S, S+1, ...;
by default the benchmark seeds ``generate.BENCHMARK_SEEDS``, broad style)
on Dask and writes DIR/sweep.json, DIR/index.html (a table linking every
scenario's viewer) and DIR/scenarios/seed-S/ (scenario.toml, plan.json,
mission.html); exit 0 when at least 95 % of them are planned, converged and
pass the check, else 1. ``view`` writes the interactive viewer of a plan
(:mod:`problems.monitoring.viewer`); exit 0 written, 2 unreadable input.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

DEFAULT_OUT = Path("out")


def _parser() -> argparse.ArgumentParser:
    from problems.monitoring.generate import BENCHMARK_SEEDS, STYLES
    from problems.monitoring.uav import CASE_STUDY

    parser = argparse.ArgumentParser(
        prog="ptr-mission", description="Plan and check UGV + multi-UAV monitoring missions (PTR)."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    plan = sub.add_parser("plan", help="plan a scenario: plan.json, figures, report.md")
    plan.add_argument("scenario", nargs="?", default=str(CASE_STUDY),
                      help="scenario TOML (default: the shipped reference scenario)")
    plan.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default: out)")
    plan.add_argument("--cluster", choices=("given", "auto"), default=None,
                      help="given: the scenario's clusters; auto: the planner forms them and their order from the "
                           "targets (default: auto for a [[targets]] scenario, given otherwise)")
    plan.add_argument("--orders", type=int, default=1,
                      help="with computed clusters: solve the UGV problem for this many candidate orders (the "
                           "shortest routes and the nearest-neighbour one) and keep the lowest T_f (default 1: "
                           "the shortest route only; each more costs one UGV solve)")
    plan.add_argument("--node-only", action="store_true",
                      help="enforce the UGV's obstacles and speed bound at the nodes only (for comparison)")
    plan.add_argument("--quiet", action="store_true", help="do not print the UGV iteration table")
    plan.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                      help="processes for the UAV sorties (default: 2, or 1 on a one-core machine)")
    check = sub.add_parser("check", help="check a plan file independently against its scenario")
    check.add_argument("scenario", help="scenario TOML")
    check.add_argument("plan", help="plan.json")
    simulate = sub.add_parser("simulate", help="execute a plan with unknown monitoring energy draws")
    simulate.add_argument("scenario", help="scenario TOML")
    simulate.add_argument("plan", help="plan.json")
    simulate.add_argument("--runs", type=int, default=50, help="runs (default 50)")
    simulate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    simulate.add_argument("--out", default=None,
                          help="folder for the energy figure and the run record of one run: run.json "
                               "(ptr-mission-run/1), simulation.md, simulation.html (default: none)")
    simulate.add_argument("--record-run", type=int, default=0, metavar="R",
                          help="the run the figure and run record show (default 0)")
    ugv = simulate.add_argument_group("UGV disturbances (default: none, the UGV follows its plan perfectly; "
                                      "docs/mission.md)")
    ugv.add_argument("--disturbance", default=None, metavar="FILE",
                     help="TOML file of disturbance parameters (keys as the options without --ugv-, with _; "
                          "stops = [[start, duration], ...]); the options override it")
    for key, option, unit, what in (
        ("speed_lag", "--ugv-speed-lag", "s", "time constant of the first-order lag of the commanded speed"),
        ("speed_noise", "--ugv-speed-noise", "m/s^2", "std of the noise acceleration, held per noise period"),
        ("noise_period", "--ugv-noise-period", "s", "span over which the noise is held (default 10)"),
        ("stop_rate", "--ugv-stop-rate", "1/s", "rate of the Poisson process of random stops"),
        ("stop_mean", "--ugv-stop-mean", "s", "mean duration of a random stop (exponential; default 60)"),
        ("heading_drift", "--ugv-heading-drift", "rad/m", "std of the per-run heading bias per metre driven"),
        ("control_period", "--ugv-control-period", "s", "period of the path-following controller (default 0.2)"),
    ):
        ugv.add_argument(option, dest=f"ugv_{key}", type=float, default=None, metavar=unit.upper().replace("/", "_"),
                         help=f"{what} [{unit}]")
    ugv.add_argument("--ugv-stop", dest="ugv_stops", action="append", default=None, metavar="START:DURATION",
                     help="a forced stop [s] (repeatable)")
    rp = simulate.add_argument_group("online re-planning (default: off, the plan executed as it is; docs/mission.md)")
    rp.add_argument("--replan", nargs="?", const="uav", default=None, choices=("uav", "ugv", "both"),
                    help="uav (the default of a bare --replan): re-solve each UAV's recovery (28) during the station "
                         "keeping toward the disturbed UGV's forecast, leave when the energy left is the re-plan's "
                         "need plus a reserve, fall back to the linear law (27); ugv: re-solve the rest of the UGV "
                         "plan (26) from its state when it falls behind or at fixed decision times, check it, "
                         "re-plan the sorties still to come on it; both: the two; without a UGV disturbance nothing "
                         "is re-planned")
    for key, unit, what in (
        ("reserve", "J", "energy kept beyond a re-plan's own need"),
        ("period", "s", "decision period during the station keeping"),
        ("trigger", "m", "forecast move that triggers a periodic re-plan"),
        ("trigger_commit", "m", "forecast move that triggers the re-plans when monitoring stops and before leaving"),
        ("deadband", "m", "forecast move beyond which the UAV corrects its recovery in flight"),
        ("guard", "s", "how long before the departure the last re-plan runs"),
        ("deadline", "s", "wall time within which a re-solve must converge to be adopted ('in time')"),
    ):
        rp.add_argument("--replan-" + key.replace("_", "-"), dest=f"replan_{key}", type=float, default=None,
                        metavar=unit.upper(), help=f"{what} [{unit}] (implies --replan uav)")
    for key, what in (
        ("period", "time between the UGV's fixed decision times"),
        ("period_lateness", "lateness below which a fixed decision time keeps the plan"),
        ("lateness", "lateness behind the plan in force that triggers a UGV re-plan"),
        ("retry", "time before a lateness re-plan is tried again"),
        ("check_every", "time between two looks at the UGV's lateness"),
        ("deadline", "wall time within which a UGV re-plan must be solved"),
        ("latency", "simulated time from a UGV re-plan's start to its adoption"),
        ("settle", "time after a UGV re-plan's adoption before its launches"),
    ):
        rp.add_argument("--replan-ugv-" + key.replace("_", "-"), dest=f"ugvreplan_{key}", type=float, default=None,
                        metavar="S", help=f"{what} [s] (implies --replan ugv)")
    sweep = sub.add_parser("sweep", help="plan and check random scenarios in parallel (Dask)")
    sweep.add_argument("--count", type=int, default=len(BENCHMARK_SEEDS),
                       help=f"number of scenarios (default {len(BENCHMARK_SEEDS)}, the benchmark seeds)")
    sweep.add_argument("--seed", type=int, default=BENCHMARK_SEEDS.start,
                       help=f"first seed (default {BENCHMARK_SEEDS.start}, the first benchmark seed)")
    sweep.add_argument("--style", choices=STYLES, default="broad",
                       help="random scenario style: broad (default) or reference (shaped like the case study)")
    sweep.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (default: local)")
    sweep.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    sweep.add_argument("--out", default=str(DEFAULT_OUT),
                       help="folder for sweep.json, index.html and scenarios/ (default: out)")
    view = sub.add_parser("view", help="write the interactive viewer of a plan (one offline HTML file)")
    view.add_argument("plan", help="plan.json")
    view.add_argument("--scenario", default=None,
                      help="scenario TOML (default: scenario.toml beside the plan, else the shipped one of its name)")
    view.add_argument("--out", default=None, help="output file (default: mission.html beside the plan)")
    view.add_argument("--run", default=None, metavar="RUN_JSON",
                      help="a run record of this plan (ptr-mission simulate --out DIR writes DIR/run.json): show the "
                           "simulated run over the plan (default output: simulation.html beside the record)")
    return parser


def _sortie_line(s) -> str:
    rec = "optimized" if s.recovery.optimized else "linear law"
    return (
        f"  target {s.target:2d} (cluster {s.cluster}, UAV {s.uav}): t_l {s.launch.t_l:7.1f}  t_b {s.launch.t_b:7.1f}"
        f"  t_e {s.recovery.t_e:7.1f}  t_r {s.recovery.t_r:7.1f}  monitoring {s.monitoring:6.1f} s"
        f" (linear {s.monitoring_linear:6.1f} s)  recovery {rec}, launch {s.launch.message}"
    )


def _print_clusters(scenario, record: dict) -> None:
    if record.get("source") != "computed":
        return
    proved = "the fewest" if record["count_optimal"] else f"lower bound {record['count_lower_bound']}"
    order = "shortest" if record["order_optimal"] else record["order_method"]
    print(f"Clusters computed: {record['count']} ({proved}, {record['method']}, {record['feasible_groups']} feasible "
          f"groups), order {order}: route {record['route_length_m'] / 1000:.2f} km (nearest neighbour "
          f"{record['nearest_neighbour_length_m'] / 1000:.2f} km), {record['seconds']:.2f} s", flush=True)
    for c in scenario.clusters:
        print(f"  cluster {c.index}: targets {', '.join(map(str, c.target_ids))}", flush=True)


def _plan(args: argparse.Namespace) -> int:
    from problems.monitoring.scenario import ScenarioError, load_scenario

    if args.workers < 1:
        print(f"ptr-mission: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as err:
        print(f"ptr-mission: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"ptr-mission: --out {out}: exists and is not a folder", file=sys.stderr)
        return 2

    # The checker, the figures and the viewer are part of the package: a module that does
    # not import is an error here, before any planning, never a skipped check.
    from problems.monitoring.check import check_plan, format_report
    from problems.monitoring.figures import write_figures
    from problems.monitoring.mission import SortieError, plan_mission
    from problems.monitoring.outputs import StagedOutputs, write_atomically
    from problems.monitoring.plan_file import write_plan
    from problems.monitoring.report import render_report
    from problems.monitoring.viewer import write_viewer

    if args.orders < 1:
        print(f"ptr-mission: --orders {args.orders}: must be >= 1", file=sys.stderr)
        return 2
    cluster = args.cluster or ("auto" if scenario.clustering == "pending" else "given")
    if cluster == "given" and scenario.clustering == "pending":
        print(f"ptr-mission: --cluster given: {scenario.source} lists targets, not clusters (use --cluster auto)",
              file=sys.stderr)
        return 2
    given = f"{len(scenario.clusters)} clusters" if cluster == "given" else "clusters to form"
    print(f"Planning {scenario.name} ({scenario.source}): {given}, "
          f"{len(scenario.targets)} targets, {len(scenario.obstacles)} obstacles, N = {scenario.N}", flush=True)
    try:
        mission = plan_mission(
            scenario,
            verbose=not args.quiet,
            on_sortie=lambda s: print(_sortie_line(s), flush=True),
            between_nodes=0 if args.node_only else None,
            cluster=cluster,
            on_clusters=_print_clusters,
            orders=args.orders,
            workers=args.workers,
        )
    except ScenarioError as err:
        print(f"ptr-mission: {err}", file=sys.stderr)
        return 2
    except SortieError as err:  # the UGV plan leaves a target no feasible sortie: nothing is written
        print(f"ptr-mission: the UAV sorties cannot be planned: {err}", file=sys.stderr)
        return 1
    scenario = mission.scenario
    for tried in mission.clustering.get("orders_tried", []):
        print(f"  order {tried['order']}: route {tried['route_length_m'] / 1000:.2f} km, UGV {tried['status']}, "
              f"T_f = {tried['T_f']:.1f} s", flush=True)
    ugv = mission.ugv.result
    tries = len(mission.ugv.attempts)
    print(f"UGV: {ugv.status.label}, T_f = {mission.ugv.t[-1]:.1f} s, {mission.ugv.iterations} iterations"
          + (f" over {tries} starts of the trust region ({ugv.message})" if tries > 1 else ""), flush=True)
    # Every output is staged beside the folder's files and moved into place
    # only once all are written (plan.json last): a run that fails or is
    # killed leaves the previous run's files untouched and consistent.
    with StagedOutputs(out) as stage:
        plan = write_plan(stage.path("plan.json"), mission)
        figures = [Path(p).name for p in write_figures(scenario, plan, stage.dir)]
        check = check_plan(scenario, plan)
        check_text, check_ok = format_report(check), check.ok
        viewer = write_viewer(stage.path("mission.html"), scenario, plan, check).name
        print(check_text, flush=True)
        report = render_report(scenario, plan, figures=figures, check_text=check_text, check_ok=check_ok)
        write_atomically(stage.path("report.md"), report)
        stage.commit(order=("report.md", "plan.json"))
    print(f"Wrote {out / 'plan.json'}, {out / 'report.md'}, {out / viewer} and {len(figures)} figures")
    return 0 if plan["status"] == "converged" and check_ok else 1


def _check_command(args: argparse.Namespace) -> int:
    from problems.monitoring.check import main_check

    return main_check(args.scenario, args.plan)


def _sweep(args: argparse.Namespace) -> int:
    from problems.monitoring.sweep import format_table, run_sweep, write_json
    from problems.monitoring.sweep_files import SweepFiles

    if args.count < 1 or args.workers < 1 or args.seed < 0:
        print(f"ptr-mission: --count and --workers must be >= 1 and --seed >= 0, got {args.count}, {args.workers}, "
              f"{args.seed}", file=sys.stderr)
        return 2
    seeds = list(range(args.seed, args.seed + args.count))
    files = SweepFiles(Path(args.out), seeds, style=args.style)
    try:
        result = run_sweep(seeds, task=files.task, scheduler=args.scheduler, workers=args.workers,
                           on_row=files.on_row, on_files=files.on_files)
    finally:
        files.close()
    print(format_table(result))
    write_json(Path(args.out) / "sweep.json", result)
    files.write_index(result)
    print(f"Wrote {Path(args.out) / 'sweep.json'} and {files.index} (every scenario's viewer)")
    return 0 if result.success_rate >= 0.95 else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ptr-mission`` with ``argv`` (default: the process arguments); return the exit status."""
    args = _parser().parse_args(argv)
    if args.command == "plan":
        return _plan(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "view":
        from problems.monitoring.viewer import main_view

        return main_view(args.plan, args.scenario, args.out, run_path=args.run)
    if args.command == "simulate":
        from problems.monitoring.disturbance import OPTIONS, DisturbanceError, disturbance_from
        from problems.monitoring.simulate import main_simulate

        try:
            disturbance = disturbance_from({key: getattr(args, f"ugv_{key}") for key in OPTIONS}, args.ugv_stops,
                                           args.disturbance)
        except DisturbanceError as err:
            print(f"ptr-mission simulate: {err}", file=sys.stderr)
            return 2
        from problems.monitoring.replan import ReplanSettings
        from problems.monitoring.ugv_replan import UgvReplanSettings

        given = {key: value for key, value in vars(args).items() if key.startswith("replan_") and value is not None}
        given_ugv = {key: value for key, value in vars(args).items()
                     if key.startswith("ugvreplan_") and value is not None}
        sides = {"uav": {"uav"}, "ugv": {"ugv"}, "both": {"uav", "ugv"}, None: set()}[args.replan]
        sides |= ({"uav"} if given else set()) | ({"ugv"} if given_ugv else set())
        replan = ugv_replan = None
        if "uav" in sides:
            try:
                replan = ReplanSettings(**{key.removeprefix("replan_"): value for key, value in given.items()})
            except ValueError as err:
                option = str(err).split(" ")[0].removeprefix("ReplanSettings.")
                print(f"ptr-mission simulate: --replan-{option.replace('_', '-')}: {err}", file=sys.stderr)
                return 2
        if "ugv" in sides:
            try:
                ugv_replan = UgvReplanSettings(**{key.removeprefix("ugvreplan_"): value
                                                  for key, value in given_ugv.items()})
            except ValueError as err:
                option = str(err).split(" ")[0].removeprefix("UgvReplanSettings.")
                print(f"ptr-mission simulate: --replan-ugv-{option.replace('_', '-')}: {err}", file=sys.stderr)
                return 2
        return main_simulate(args.scenario, args.plan, runs=args.runs, seed=args.seed, out_dir=args.out,
                             disturbance=disturbance, replan=replan, record_run=args.record_run,
                             ugv_replan=ugv_replan)
    return _check_command(args)


if __name__ == "__main__":
    sys.exit(main())
