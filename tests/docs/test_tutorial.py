"""docs/tutorial.md runs: its ```python blocks, in order, in one namespace.

The page's own ``assert`` statements are the checks; a failure points at the
line of the Markdown file.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import pytest

import ptr.registry

PAGE = Path(__file__).resolve().parents[2] / "docs" / "tutorial.md"
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)


def python_blocks(text: str) -> list[tuple[int, str]]:
    """``(line of the block's first code line, code)`` of every ```python block."""
    return [
        (text.count("\n", 0, m.start(2)) + 1, m.group(2))
        for m in FENCE.finditer(text)
        if m.group(1) == "python"
    ]


def test_blocks_are_found() -> None:
    blocks = python_blocks(PAGE.read_text(encoding="utf-8"))
    assert len(blocks) >= 10
    assert all(code.strip() for _, code in blocks)
    assert python_blocks("a\n```python\nx = 1\n```\n```text\nno\n```\n") == [(3, "x = 1\n")]


def test_relative_links_resolve() -> None:
    text = PAGE.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", text):
        assert (PAGE.parent / target).exists(), f"docs/tutorial.md links to missing {target}"


def test_tutorial_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # The page writes its figures under tempfile's folder and registers
    # "zermelo": keep both inside this test.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(ptr.registry, "_factories", dict(ptr.registry._factories))
    monkeypatch.setattr(ptr.registry, "_settings", dict(ptr.registry._settings))
    namespace: dict[str, object] = {"__name__": "tutorial"}
    for line, code in python_blocks(PAGE.read_text(encoding="utf-8")):
        # Pad so that tracebacks give the line in docs/tutorial.md.
        exec(compile("\n" * (line - 1) + code, str(PAGE), "exec"), namespace)
    assert sorted(p.name for p in tmp_path.glob("zermelo-*/*.png")) == ["zermelo.png", "zermelo_island.png"]
