"""``index.html`` of a sweep: every scenario in a sortable table, linked to its viewer.

    write_index(out / "index.html", rows, links={seed: "scenarios/seed-7/mission.html"}, pending=[8, 9])

One plain HTML page, no library and no network: a table with a row per
scenario (seed, status, check, size, T_f, iterations, time, the first
violations) and a link to its viewer (:mod:`problems.monitoring.viewer`);
a click on a column's header sorts by it (again: the other way). The sweep
rewrites it (atomically) as scenarios finish, so it can be opened while the
sweep runs; seeds still running are listed below the table.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from problems.monitoring.outputs import write_atomically

_COLUMNS = (  # key, header, numeric
    ("seed", "seed", True),
    ("ok", "ok", False),
    ("status", "status", False),
    ("check", "check", False),
    ("clusters", "clusters", True),
    ("targets", "targets", True),
    ("obstacles", "obstacles", True),
    ("N", "N", True),
    ("T_f", "T_f [s]", True),
    ("ugv_iterations", "UGV iterations", True),
    ("total_s", "planning [s]", True),
    ("viewer", "viewer", False),
    ("error", "first violations / error", False),
)

_STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 16px; }
table { border-collapse: collapse; }
th { cursor: pointer; background: #f0f0f0; border-bottom: 2px solid #999; padding: 4px 8px; white-space: nowrap;
     user-select: none; }
th[aria-sort="ascending"]::after { content: " \\25B2"; }
th[aria-sort="descending"]::after { content: " \\25BC"; }
td { border-bottom: 1px solid #ddd; padding: 3px 8px; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.bad td { background: #fde9e9; }
td.error { max-width: 520px; font-size: 12px; color: #700; }
.ok { color: #176b17; font-weight: 600; } .no { color: #b00; font-weight: 600; }
"""

# Sort the table's body by a column: numbers by data-value, text by its content.
_SCRIPT = """
document.querySelectorAll("th").forEach(function (th, col) {
  th.addEventListener("click", function () {
    const table = th.closest("table"), body = table.tBodies[0];
    const dir = th.getAttribute("aria-sort") === "ascending" ? -1 : 1;
    table.querySelectorAll("th").forEach(function (h) { h.removeAttribute("aria-sort"); });
    th.setAttribute("aria-sort", dir === 1 ? "ascending" : "descending");
    const numeric = th.dataset.numeric === "1";
    const key = function (tr) {
      const td = tr.children[col];
      if (!numeric) { return td.textContent.trim().toLowerCase(); }
      const v = parseFloat(td.dataset.value);
      return isNaN(v) ? Infinity : v;
    };
    const rows = Array.from(body.rows);
    rows.sort(function (a, b) { const x = key(a), y = key(b); return (x < y ? -1 : x > y ? 1 : 0) * dir; });
    rows.forEach(function (tr) { body.appendChild(tr); });
  });
});
"""


def _value(row: Any, key: str) -> Any:
    return row[key] if isinstance(row, Mapping) else getattr(row, key)


def _cell(row: Any, key: str, numeric: bool, link: str | None) -> str:
    if key == "viewer":
        return f"<td><a href='{html.escape(link)}'>mission.html</a></td>" if link else "<td>-</td>"
    if key == "ok":
        ok = bool(_value(row, "ok"))
        return f"<td class='{'ok' if ok else 'no'}'>{'yes' if ok else 'NO'}</td>"
    if key == "check":
        if _value(row, "status") == "error":
            text = "error"
        elif _value(row, "check_ok"):
            text = "OK"
        else:
            text = f"{_value(row, 'violations')} violations"
        return f"<td>{text}</td>"
    value = _value(row, key)
    if key == "error":
        text = str(value or "")
        short = text if len(text) <= 240 else text[:237] + "..."
        return f"<td class='error' title='{html.escape(text)}'>{html.escape(short)}</td>"
    if numeric:
        v = float(value) if value is not None else math.nan
        shown = "-" if not math.isfinite(v) else (f"{v:.1f}" if key in ("T_f", "total_s") else f"{v:g}")
        return f"<td class='num' data-value='{'' if not math.isfinite(v) else repr(v)}'>{shown}</td>"
    return f"<td>{html.escape(str(value))}</td>"


def render_index(rows: Sequence[Any], links: Mapping[int, str], pending: Sequence[int] = (),
                 title: str = "Sweep", summary: str = "") -> str:
    """The page: ``rows`` (:class:`~problems.monitoring.sweep.SweepRow` or their dicts), each linked to
    ``links[seed]`` when it has a viewer; ``pending``: seeds not finished yet."""
    done = len(rows)
    ok = sum(bool(_value(r, "ok")) for r in rows)
    head = "".join(f"<th data-numeric='{1 if numeric else 0}'>{html.escape(label)}</th>"
                   for _, label, numeric in _COLUMNS)
    body = []
    for r in sorted(rows, key=lambda r: _value(r, "seed")):
        seed = int(_value(r, "seed"))
        cells = "".join(_cell(r, key, numeric, links.get(seed)) for key, _, numeric in _COLUMNS)
        body.append(f"<tr data-seed='{seed}'{'' if _value(r, 'ok') else ' class=bad'}>{cells}</tr>")
    waiting = (f"<p>Still running or queued ({len(pending)}): {', '.join(str(s) for s in sorted(pending))}. "
               "Reload to see them.</p>") if pending else ""
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>"
        f"<h1>{html.escape(title)}</h1>"
        f"<p>{ok}/{done} scenarios planned, converged and passing the independent check"
        f"{f' ({100 * ok / done:.0f} %)' if done else ''}. {html.escape(summary)} "
        "Click a column's header to sort by it.</p>"
        f"<table id='sweep'><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>{waiting}"
        f"<script>{_SCRIPT}</script></body></html>\n"
    )


def write_index(path: str | Path, rows: Sequence[Any], links: Mapping[int, str], pending: Sequence[int] = (),
                title: str = "Sweep", summary: str = "") -> Path:
    """Write :func:`render_index` to ``path`` atomically; return the path."""
    write_atomically(path, render_index(rows, links, pending, title, summary))
    return Path(path)
