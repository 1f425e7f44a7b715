"""PTR vs OpenSCvx 0.5.2 on OpenSCvx's own example problems.

    bash scripts/openscvx-venv      # once: OpenSCvx 0.5.2 in .venv-openscvx/ (git-ignored)
    python -m benchmarks.openscvx_peer [--repeats 5] [--cases dubins_car,...]
        [--openscvx-python PYTHON | --ptr-only] [--out benchmarks/results/openscvx_peer.json]

For each case (``benchmarks/peer_problems.py``: Dubins car, brachistochrone,
double-integrator drone racing through 10 gates, 6-DoF quadrotor around 3
ellipsoids), both tools solve the same problem from the same guess:

* PTR here, in-process (compile once, then ``--repeats`` warm solves; the
  median is reported) and as a cold process (a fresh ``python -c``: imports,
  JIT, CVXPY canonicalization, one solve; the wall time of the whole process);
* OpenSCvx in a subprocess of its own virtualenv
  (``benchmarks/openscvx_runner.py``, JSON over stdout): ``initialize()``,
  one solve, then ``--repeats`` times ``reset()`` + ``solve()``; and cold, a
  fresh process that builds, initializes and solves once.

Both answers are judged the same way (``peer_problems.true_defect`` and
``path_violation``): the returned nodes and first-order-hold inputs are
re-integrated with scipy (DOP853, tolerance 1e-12) from every node, and the
path constraints (state bounds, obstacles) are checked on 40 instants of every
interval. OpenSCvx's defect is also given under the input interpolation its
0.5.2 integrator actually uses (``u_k + n/(n-1) tau (u_{k+1} - u_k)``, see
``benchmarks/README.md``).

OpenSCvx's interpreter is ``--openscvx-python``, else ``$PTR_OPENSCVX_PYTHON``,
else ``.venv-openscvx/bin/python`` in the project root (what
``scripts/openscvx-venv`` creates). When it is missing or lacks OpenSCvx 0.5.2
the benchmark stops at once with one message saying how to set it up (exit 2);
``--ptr-only`` runs the PTR side alone.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks._results import bar_chart, write_results

ROOT = Path(__file__).resolve().parent.parent
RUNNER = Path(__file__).resolve().parent / "openscvx_runner.py"
OPENSCVX_VERSION = "0.5.2"
OPENSCVX_ENV = "PTR_OPENSCVX_PYTHON"
#: Where ``scripts/openscvx-venv`` puts OpenSCvx's own virtualenv (git-ignored).
OPENSCVX_VENV = ROOT / ".venv-openscvx"
SETUP = "bash scripts/openscvx-venv"

COLD_PTR = """
import ptr
from benchmarks import peer_problems as pp
case = pp.CASES[{name!r}]()
result = ptr.Solver(case.problem, case.settings).solve()
print(result.status.label, result.tf)
"""


def openscvx_python(option: str | None = None, environ: dict | None = None) -> tuple[Path, str]:
    """OpenSCvx's interpreter and where it came from: ``option``
    (``--openscvx-python``), else ``$PTR_OPENSCVX_PYTHON``, else the project's
    ``.venv-openscvx/bin/python``."""
    environ = os.environ if environ is None else environ
    if option:
        return Path(option), "--openscvx-python"
    if environ.get(OPENSCVX_ENV):
        return Path(environ[OPENSCVX_ENV]), f"${OPENSCVX_ENV}"
    return OPENSCVX_VENV / "bin" / "python", "the default"


def openscvx_missing(python: Path) -> str | None:
    """Why ``python`` cannot run OpenSCvx's side of the benchmark (None: it can):
    it does not exist, does not run, or has no ``openscvx`` or another version
    than :data:`OPENSCVX_VERSION` (read from its metadata, without importing it)."""
    if not python.is_file():
        return f"{python} does not exist"
    probe = "import importlib.metadata as m; print(m.version('openscvx'))"
    try:
        proc = subprocess.run([str(python), "-c", probe], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f"{python} does not run ({err})"
    if proc.returncode != 0:
        return f"{python} has no openscvx package"
    version = proc.stdout.strip()
    if version != OPENSCVX_VERSION:
        return f"{python} has openscvx {version}, the benchmark is written for {OPENSCVX_VERSION}"
    return None


def _env() -> dict:
    return {**os.environ, "PYTHONWARNINGS": "ignore", "PYTHONPATH": str(ROOT)}


def ptr_cold(name: str) -> tuple[float, float]:
    """Wall seconds of a fresh process (import, build, solve once): with an
    empty JAX compilation cache, then again with the cache that one filled
    (``ptr`` keeps JAX's persistent cache on by default)."""
    import tempfile

    times = []
    with tempfile.TemporaryDirectory() as cache:
        for _ in range(2):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", COLD_PTR.format(name=name)], check=True,
                           env={**_env(), "PTR_JAX_CACHE": cache}, cwd=ROOT, stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - t0)
    return times[0], times[1]


def run_ptr(name: str, repeats: int) -> dict:
    import ptr
    from benchmarks import peer_problems as pp

    case = pp.CASES[name]()
    t0 = time.perf_counter()
    solver = ptr.Solver(case.problem, case.settings)
    t_build = time.perf_counter() - t0
    first = solver.solve()
    warm = [solver.solve() for _ in range(repeats)]
    times = [r.timings["total"] for r in warm]
    r = warm[sorted(range(repeats), key=lambda i: times[i])[repeats // 2]]
    defect = pp.true_defect(case.f_np, r.t, r.X, r.U)
    scale = case.meta.get("tf_per_cost", 1.0)
    trace = [{"t_final": scale * h.cost, "defect": h.defect, "vc": h.vc, "elapsed_s": h.t_total} for h in r.history]
    return {
        "status": r.status.label,
        "converged": r.converged,
        "t_final": r.tf,
        "t_final_first_solve": first.tf,
        "t_final_warm_all": [w.tf for w in warm],
        "iterations": r.iterations,
        "iterations_first_solve": first.iterations,
        "compile_jit_s": solver.compile_times["jit"],
        "compile_cvxpy_s": solver.compile_times["cvxpy"],
        "build_s": t_build,
        "first_solve_s": first.timings["total"],
        "warm_solve_s": statistics.median(times),
        "warm_per_iteration_ms": 1e3 * r.timings["total"] / r.iterations,
        "share_backend": r.timings["solver"] / r.timings["total"],
        "defect_multiple_shooting": defect["multiple_shooting"],
        "defect_single_shooting": defect["single_shooting"],
        "path_violation": pp.path_violation(case.f_np, case.path, r.t, r.X, r.U),
        **dict(zip(("cold_process_s", "cold_cached_s"), ptr_cold(name), strict=True)),
        "trace": trace,
        "X": r.X.tolist(), "U": r.U.tolist(), "t": r.t.tolist(),
        "settings": {k: (v.name if hasattr(v, "name") else v) for k, v in vars(case.settings).items()
                     if k != "solver_options"},
    }


def _runner(python: str, name: str, *extra: str) -> dict:
    proc = subprocess.run([python, str(RUNNER), name, *extra], capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_openscvx(python: str, name: str, repeats: int) -> dict:
    from benchmarks import peer_problems as pp

    case = pp.CASES[name]()
    d = _runner(python, name, "--repeats", str(repeats))
    t0 = time.perf_counter()
    _runner(python, name, "--cold")
    cold = time.perf_counter() - t0
    X, U = np.array(d["X"]), np.array(d["U"])
    n = len(X)
    s = np.array(d["time_dilation"])
    t = np.concatenate([[0.0], np.cumsum(s[:-1] / (n - 1))])  # ZOH dilation: interval k lasts s_k / (n - 1)
    std = pp.true_defect(case.f_np, t, X, U)
    own = pp.true_defect(case.f_np, t, X, U, slope=n / (n - 1))
    guess = case.problem.guess(case.problem.constant_values())
    nx = case.problem.nx
    return {
        "converged": d["converged"],
        "iterations": d["iterations"],
        "t_final": d["t_final"],
        "t_final_from_dilation": float(t[-1]),
        "float_dtype": d["float_dtype"],
        "import_s": d["import_s"],
        "initialize_s": d["initialize_s"],
        "first_solve_s": d["first_solve_s"],
        "warm_solve_s": statistics.median(d["warm_solve_s"]),
        "warm_solve_all_s": d["warm_solve_s"],
        "warm_per_iteration_ms": 1e3 * statistics.median(d["warm_solve_s"]) / max(d["iterations"], 1),
        "defect_multiple_shooting": std["multiple_shooting"],
        "defect_single_shooting": std["single_shooting"],
        "defect_own_interpolation": own["multiple_shooting"],
        "path_violation": pp.path_violation(case.f_np, case.path, t, X, U),
        "path_violation_own_interpolation": pp.path_violation(case.f_np, case.path, t, X, U, slope=n / (n - 1)),
        "cold_process_s": cold,
        # the same guess as PTR's (states and inputs; OpenSCvx appends time, CTCS states and the dilation)
        "guess_matches_ptr": bool(np.allclose(np.array(d["x_guess"])[:, :nx], guess.X, atol=1e-9)
                                  and np.allclose(np.array(d["u_guess"])[:, :case.problem.nu], guess.U, atol=1e-9)),
        "X": d["X"], "U": d["U"], "t": t.tolist(),
    }


def fmt_row(case: str, tool: str, r: dict) -> str:
    cached = f"{r['cold_cached_s']:7.2f}" if "cold_cached_s" in r else f"{'-':>7s}"
    return (f"{case:40s} {tool:9s} {r['t_final']:10.5f} {r['iterations']:5d} {1e3 * r['warm_solve_s']:9.1f} "
            f"{r['warm_per_iteration_ms']:7.2f} {r['cold_process_s']:7.2f} {cached} "
            f"{r['defect_multiple_shooting']:9.1e} {r['defect_single_shooting']:9.1e} {r['path_violation']:9.1e}")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; the exit status (2: no usable OpenSCvx interpreter, one message on stderr)."""
    from benchmarks import peer_problems as pp

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cases", default=",".join(pp.CASES))
    peer = parser.add_mutually_exclusive_group()
    peer.add_argument("--openscvx-python", default=None,
                      help=f"OpenSCvx {OPENSCVX_VERSION}'s interpreter (default: ${OPENSCVX_ENV}, else "
                           f"{OPENSCVX_VENV.relative_to(ROOT)}/bin/python, made by `{SETUP}`)")
    peer.add_argument("--ptr-only", action="store_true", help="run the PTR side only")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/openscvx_peer.json")
    args = parser.parse_args(argv)
    have_peer = not args.ptr_only
    python, source = openscvx_python(args.openscvx_python)
    if have_peer:
        why = openscvx_missing(python)
        if why:
            print(f"benchmarks.openscvx_peer: no OpenSCvx {OPENSCVX_VERSION} interpreter: {why} (from {source}). "
                  f"Create one with `{SETUP}` (a virtualenv in {OPENSCVX_VENV.relative_to(ROOT)}/, git-ignored), "
                  f"or point --openscvx-python or ${OPENSCVX_ENV} at one; --ptr-only runs PTR alone.",
                  file=sys.stderr)
            return 2
    rows = []
    for name in args.cases.split(","):
        case = pp.CASES[name]()
        row = {"case": name, "label": case.label, "t_opt": case.t_opt, "t_opt_note": case.t_opt_note,
               "ptr": run_ptr(name, args.repeats)}
        if have_peer:
            row["openscvx"] = run_openscvx(str(python), name, args.repeats)
        rows.append(row)
        print(f"done {name}", flush=True)

    header = (f"{'case':40s} {'tool':9s} {'t_f':>10s} {'iters':>5s} {'warm ms':>9s} {'ms/it':>7s} {'cold s':>7s} "
              f"{'cached':>7s} {'defect':>9s} {'def(1sh)':>9s} {'path':>9s}")
    print(header)
    print("-" * len(header))
    for row in rows:
        label = row["label"] + (f" (t* {row['t_opt']:.4f})" if row["t_opt"] else "")
        print(fmt_row(label, "PTR", row["ptr"]))
        if "openscvx" in row:
            print(fmt_row("", "OpenSCvx", row["openscvx"]))
    if have_peer:
        print("\nOpenSCvx defect under its own interpolation u_k + n/(n-1) tau (u_{k+1} - u_k):")
        for row in rows:
            o = row["openscvx"]
            print(f"  {row['case']:20s} defect {o['defect_own_interpolation']:.1e}, path "
                  f"{o['path_violation_own_interpolation']:.1e}  (float dtype {o['float_dtype']}, "
                  f"same guess as PTR: {o['guess_matches_ptr']})")
        print("\ntargets (PTR):")
        for row in rows:
            p, o = row["ptr"], row["openscvx"]
            checks = {
                "t_f <= OpenSCvx": p["t_final"] <= o["t_final"] * (1 + 1e-9),
                "defect < 1e-6": p["defect_multiple_shooting"] < 1e-6,
                "warm >= 2x faster": o["warm_solve_s"] >= 2 * p["warm_solve_s"],
                "cold < 5 s": p["cold_process_s"] < 5.0,
                "cold < 5 s, compilation cached": p["cold_cached_s"] < 5.0,
            }
            if row["case"] in ("dubins_car", "brachistochrone"):
                checks["within 0.5 % of t*"] = p["t_final"] <= 1.005 * row["t_opt"]
            row["targets"] = checks
            # the first PTR iterate at least as good as OpenSCvx's answer: t_f no larger, its
            # (scaled, per-interval) defect within PTR's tolerance
            elapsed, hit = 0.0, None
            for k, h in enumerate(p["trace"], start=1):
                elapsed += h["elapsed_s"]
                if h["t_final"] <= o["t_final"] and h["defect"] <= 1e-6 and h["vc"] <= 1e-7:
                    hit = {"iteration": k, "elapsed_s": elapsed, "t_final": h["t_final"]}
                    break
            row["ptr_matches_openscvx_at"] = hit
            print(f"  {row['case']:20s} " + ", ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in checks.items()))
            if hit:
                print(f"  {'':20s} PTR is at t_f {hit['t_final']:.5f} <= OpenSCvx's, with defect <= 1e-6, after "
                      f"{hit['iteration']} iterations, {1e3 * hit['elapsed_s']:.1f} ms")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, json.dumps({"machine_cores": os.cpu_count(), "cases": rows}, indent=1))
    tools = [("PTR", "ptr")] + ([("OpenSCvx 0.5.2", "openscvx")] if have_peer else [])
    cats = [r["case"] for r in rows]

    def col(key: str, tool: str) -> list:
        return [r[tool].get(key) if tool in r else None for r in rows]

    bar_chart(args.out.with_suffix(".png"), "PTR vs OpenSCvx 0.5.2 on its own examples (same machine, same run)",
              cats, [("warm solve [s]", {t: col("warm_solve_s", k) for t, k in tools}, True),
                     ("cold process [s]", {t: col("cold_process_s", k) for t, k in tools}, True),
                     ("true defect (re-integrated)", {t: col("defect_multiple_shooting", k) for t, k in tools}, True),
                     ("t_f reached", {t: col("t_final", k) for t, k in tools}, False)])
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
