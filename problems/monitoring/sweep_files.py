"""What ``ptr-mission sweep`` writes and shows while it runs.

- ``DIR/scenarios/seed-S/``: each scenario's ``scenario.toml``, ``plan.json``
  and viewer ``mission.html``, written as the scenario finishes (staged and
  moved in together, :class:`~problems.monitoring.outputs.StagedOutputs`);
- ``DIR/index.html``: every scenario in a sortable table linked to its viewer
  (:mod:`problems.monitoring.sweep_index`), rewritten as scenarios finish;
- on the terminal, a progress bar (:mod:`problems.monitoring.progress`) with
  done/total, the failures so far and an ETA, and one line per scenario.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path

from problems.monitoring.generate import Style
from problems.monitoring.outputs import StagedOutputs, write_atomically
from problems.monitoring.progress import progress_bar, write_line
from problems.monitoring.sweep import SweepResult, SweepRow, plan_and_check
from problems.monitoring.sweep_index import write_index

INDEX = "index.html"


def row_line(r: SweepRow) -> str:
    """The line printed for one finished scenario."""
    return (f"  seed {r.seed}: {'ok' if r.ok else 'FAILED'} ({r.status}, {r.ugv_iterations} UGV iterations, "
            f"{r.total_s:.0f} s) {'' if r.ok else r.error[:160]}")


class SweepFiles:
    """The outputs of a sweep of ``seeds`` into ``out`` (module docstring); its methods are
    :func:`~problems.monitoring.sweep.run_sweep`'s callbacks."""

    def __init__(self, out: Path, seeds: Sequence[int], style: Style = "broad") -> None:
        self.out = Path(out)
        self.seeds = list(seeds)
        self.style = style
        #: The Dask task: plan and check a seed drawn in ``style``, and return its files' texts.
        self.task = functools.partial(plan_and_check, files=True, style=style)
        self.index = self.out / INDEX
        self.rows: dict[int, SweepRow] = {}
        self.links: dict[int, str] = {}
        self.failures = 0
        self.out.mkdir(parents=True, exist_ok=True)
        self.bar = progress_bar(total=len(self.seeds), desc="sweep", unit="scenario")
        self.bar.set_postfix(failed=0)
        self._index()

    def folder(self, seed: int) -> Path:
        """Where scenario ``seed``'s files go."""
        return self.out / "scenarios" / f"seed-{seed}"

    def on_files(self, row: SweepRow, files: dict[str, str]) -> None:
        """Write a finished scenario's files (together) and remember its viewer's link."""
        with StagedOutputs(self.folder(row.seed)) as stage:
            for name, text in files.items():
                write_atomically(stage.path(name), text)
            stage.commit(order=("mission.html", "plan.json"))
        if "mission.html" in files:
            self.links[row.seed] = (self.folder(row.seed) / "mission.html").relative_to(self.out).as_posix()

    def on_row(self, row: SweepRow) -> None:
        """A scenario finished: the bar, its line, the index."""
        self.rows[row.seed] = row
        self.failures += not row.ok
        self.bar.update(1)
        self.bar.set_postfix(failed=self.failures)
        write_line(self.bar, row_line(row))
        self._index()

    def close(self) -> None:
        """Close the progress bar."""
        self.bar.close()

    def _index(self, summary: str = "") -> None:
        pending = [s for s in self.seeds if s not in self.rows]
        write_index(self.index, list(self.rows.values()), self.links, pending,
                    title=f"Sweep of {len(self.seeds)} random {self.style} scenarios "
                          f"(seeds {self.seeds[0]}-{self.seeds[-1]})",
                    summary=summary)

    def write_index(self, result: SweepResult) -> Path:
        """The final index, with the sweep's summary line."""
        failed = f"; {len(result.failed_tasks)} tasks failed (seeds {result.failed_tasks})" if result.failed_tasks \
            else ""
        self.rows = {r.seed: r for r in result.rows}
        self._index(summary=f"{result.wall_s:.0f} s on {result.scheduler}{failed}.")
        return self.index
