"""Where benchmarks write their JSON: whole files only (written beside, renamed)."""

from __future__ import annotations

from pathlib import Path

from problems.monitoring.outputs import write_atomically


def write_results(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, creating its folder."""
    write_atomically(Path(path), text)
