"""The per-iteration table that PTR prints (silenced with ``verbose=False``)."""

from __future__ import annotations

import sys
from typing import TextIO

from ptr.result import IterationRecord

_COLUMNS = (
    # header, width, formatter
    ("iter", 4, lambda r: f"{r.iteration:4d}"),
    ("", 1, lambda r: ("~" if r.nonmonotone else " ") if r.accepted else ("x" if r.subproblem.usable else "!")),
    ("cost", 13, lambda r: f"{r.cost:13.6e}"),
    ("defect", 9, lambda r: f"{r.defect:9.2e}"),
    ("viol", 9, lambda r: f"{r.violation:9.2e}"),
    ("vc", 9, lambda r: f"{r.vc:9.2e}"),
    ("predicted", 10, lambda r: f"{r.predicted:10.3e}"),
    ("rho", 7, lambda r: f"{r.rho:7.3f}" if abs(r.rho) < 1e3 else f"{r.rho:7.0e}"),
    ("step", 9, lambda r: f"{r.step:9.2e}"),
    ("w_tr", 8, lambda r: f"{r.w_tr:8.1e}"),
    ("soc", 3, lambda r: "yes" if r.corrected else ""),
    ("subproblem", 18, lambda r: f"{r.subproblem.value:>18s}"),
    ("ms", 8, lambda r: f"{1e3 * r.t_total:8.1f}"),
)

#: What the table's columns mean, printed under its header.
LEGEND = ("x: step refused (rho below the trust region's accept threshold), ~: accepted by the non-monotone test, "
          "!: subproblem failed; "
          "predicted: merit decrease the subproblem promised; rho = actual / predicted; soc: second-order correction")


class IterationLog:
    """Writes a header, then one line per :class:`IterationRecord`."""

    def __init__(self, title: str, enabled: bool = True, stream: TextIO | None = None) -> None:
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stdout
        self.title = title

    def header(self) -> None:
        if not self.enabled:
            return
        names = " ".join(f"{name:>{width}s}" for name, width, _ in _COLUMNS)
        print(f"PTR: {self.title}", file=self.stream)
        print(LEGEND, file=self.stream)
        print(names, file=self.stream)
        print("-" * len(names), file=self.stream)

    def row(self, record: IterationRecord) -> None:
        if self.enabled:
            print(" ".join(fmt(record) for _, _, fmt in _COLUMNS), file=self.stream, flush=True)

    def footer(self, text: str) -> None:
        if self.enabled:
            print(text, file=self.stream, flush=True)
