"""The ``ptr`` command: list the registered problems, solve one by name.

    ptr list
    ptr solve NAME [--quiet] [--json FILE]

Exit status: 0 converged, 1 solved but not converged (or a subproblem
failed), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

import numpy as np


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ptr", description="Penalized-trust-region SCP: run registered problems.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the registered problems")
    solve = sub.add_parser("solve", help="solve a registered problem with its recommended settings")
    solve.add_argument("name", help="problem name (see `ptr list`)")
    solve.add_argument("--quiet", action="store_true", help="do not print the iteration table")
    solve.add_argument("--json", metavar="FILE", help="write the solution and history to FILE")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ptr`` with ``argv`` (default: the process arguments); return the exit status."""
    args = _parser().parse_args(argv)
    import ptr
    from ptr.registry import recommended_settings

    if args.command == "list":
        for name in ptr.available():
            print(name)
        return 0
    try:
        factory = ptr.get(args.name)
    except KeyError as err:
        print(f"ptr: {err.args[0]}", file=sys.stderr)
        return 2
    settings = ptr.Settings(**{**recommended_settings(args.name), "verbose": not args.quiet})
    result = ptr.Solver(factory(), settings).solve()
    print(f"{args.name}: {result.status.label}, cost {result.cost:.6g}, final time {result.tf:.6g}, "
          f"{result.iterations} iterations, {1e3 * result.timings['total']:.1f} ms")
    if args.json:
        payload = {
            "problem": args.name,
            "status": result.status.label,
            "cost": result.cost,
            "t": result.t.tolist(),
            "X": np.asarray(result.X).tolist(),
            "U": np.asarray(result.U).tolist(),
            "history": [
                {"iteration": r.iteration, "cost": r.cost, "defect": r.defect, "vc": r.vc, "step": r.step}
                for r in result.history
            ],
        }
        tmp = f"{args.json}.tmp"
        with open(tmp, "w") as fh:
            json.dump(payload, fh, indent=1)
        import os

        os.replace(tmp, args.json)
    return 0 if result.converged else 1


if __name__ == "__main__":
    sys.exit(main())
