"""Where benchmarks write their JSON: whole files only (written beside, renamed)."""

from __future__ import annotations

from pathlib import Path

from problems.monitoring.outputs import write_atomically


def write_results(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, creating its folder."""
    write_atomically(Path(path), text)


def bar_chart(
    path: Path,
    title: str,
    categories: list[str],
    panels: list[tuple[str, dict[str, list[float | None]], bool]],
) -> None:
    """A PNG of grouped bars, one panel per ``(y label, {series: values per category}, log scale)``;
    ``None`` or non-finite values are left out (a case a tool did not run)."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from problems.monitoring.outputs import write_figure

    fig, axes = plt.subplots(len(panels), 1, figsize=(max(6.0, 0.9 * len(categories) + 3), 3.2 * len(panels)),
                             squeeze=False)
    x = list(range(len(categories)))
    for ax, (ylabel, series, log) in zip(axes[:, 0], panels, strict=True):
        width = 0.8 / max(1, len(series))
        for i, (name, values) in enumerate(series.items()):
            pts = [(xi + (i - (len(series) - 1) / 2) * width, v) for xi, v in zip(x, values, strict=True)
                   if v is not None and math.isfinite(v) and (v > 0 or not log)]
            if pts:
                ax.bar([p[0] for p in pts], [p[1] for p in pts], width, label=name, color=f"C{i}")
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        ax.set_xticks(x)
        ax.set_xticklabels(categories, rotation=20, ha="right", fontsize=7)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    axes[0, 0].set_title(title, fontsize=9)
    fig.tight_layout()
    try:
        write_figure(fig, Path(path), 120)
    finally:
        plt.close(fig)
