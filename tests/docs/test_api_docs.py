"""The API reference: every public name has a docstring, and pdoc builds it
without a warning (when pdoc, from the ``docs`` extra, is installed)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

BUILD_SCRIPT = Path(__file__).resolve().parents[2] / "docs" / "build_api.py"


def _build_api() -> ModuleType:
    spec = importlib.util.spec_from_file_location("docs_build_api", BUILD_SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return module


def test_every_public_name_has_a_docstring() -> None:
    missing, _advice = _build_api().missing_docstrings()
    assert not missing, "public names without a docstring:\n  " + "\n  ".join(missing)


def test_the_check_sees_what_it_should() -> None:
    api = _build_api()
    modules = {dotted for package in api.CHECKED for dotted, _ in api._modules(package)}
    assert {"ptr", "ptr.solver", "ptr.problem", "problems.monitoring", "problems.monitoring.mission"} <= modules
    assert "Problem" in api._ptr_all() and api._ptr_exports()["Problem"] == "ptr.problem"


def test_the_check_finds_a_missing_docstring(tmp_path: Path) -> None:
    api = _build_api()
    source = tmp_path / "demo.py"
    source.write_text(
        '"""A module."""\n'
        "def documented():\n    '''Yes.'''\n"
        "def bare():\n    pass\n"
        "def _private():\n    pass\n"
        "class Thing:\n    def method(self):\n        pass\n"
    )
    missing, advice, defs = api._scan("demo", source)
    assert missing == ["demo.bare", "demo.Thing"]
    assert advice == ["demo.Thing.method"]
    assert set(defs) == {"documented", "bare", "_private", "Thing"}


def test_pdoc_builds_without_warnings(tmp_path: Path) -> None:
    pytest.importorskip("pdoc", reason='pdoc is not installed (the docs extra: pip install -e ".[docs]")')
    api = _build_api()
    warnings = api.build(tmp_path)
    assert not warnings, "pdoc warned:\n  " + "\n  ".join(warnings)
    for page in ("index.html", "ptr.html", "ptr/solver.html", "problems/monitoring/mission.html"):
        assert (tmp_path / page).is_file(), page
