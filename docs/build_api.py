"""Build the API reference from docstrings with pdoc, after checking that every
public name has a docstring.

    python docs/build_api.py [--out DIR] [--check-only]

Run through ``bash scripts/docs``, which installs pdoc from the project's
``docs`` extra first. The docstring check needs nothing beyond the standard
library (it reads the sources with :mod:`ast`, importing nothing) and also runs
in the normal test suite (``tests/docs/test_api_docs.py``).

Public, and so checked: every module of ``ptr/`` and ``problems/monitoring/``;
every module-level function and class in them whose name has no leading
underscore (when a module sets ``__all__``, exactly the names it lists); and
every name in ``ptr.__all__``. Public methods and properties of those classes
are listed too, as advice only: they do not fail the check.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import re
import shutil
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# What the reference documents: these packages, with their submodules ...
DOCUMENTED = ("ptr", "problems")
# ... and where a missing docstring fails the check.
CHECKED = ("ptr", "problems/monitoring")
PDOC_OPTIONS = {"docformat": "google", "show_source": True, "search": True}


def _modules(package: str) -> Iterator[tuple[str, Path]]:
    """``(dotted name, path)`` of every module directly in ``package``."""
    folder = ROOT / package
    for path in sorted(folder.glob("*.py")):
        dotted = package.replace("/", ".")
        yield (dotted if path.stem == "__init__" else f"{dotted}.{path.stem}"), path


def _declared_all(tree: ast.Module) -> list[str] | None:
    """The module's literal ``__all__``, if it sets one."""
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        else:
            continue
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets) and node.value is not None:
            return [str(v) for v in ast.literal_eval(node.value)]
    return None


def _public(name: str) -> bool:
    return not name.startswith("_")


Definition = ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef


def _scan(dotted: str, path: Path) -> tuple[list[str], list[str], dict[str, Definition]]:
    """``(missing, advice, definitions)`` of one module: public names without a
    docstring (the module itself, functions, classes), public methods without
    one, and every top-level definition by name."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    missing: list[str] = []
    advice: list[str] = []
    if not ast.get_docstring(tree):
        missing.append(f"{dotted} (module)")
    defs = {n.name: n for n in tree.body if isinstance(n, Definition)}
    declared = _declared_all(tree)
    names = [n for n in declared if n in defs] if declared is not None else [n for n in defs if _public(n)]
    for name in names:
        node = defs[name]
        if not ast.get_docstring(node):
            missing.append(f"{dotted}.{name}")
        if isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef) and _public(item.name):
                    if not ast.get_docstring(item):
                        advice.append(f"{dotted}.{name}.{item.name}")
    return missing, advice, defs


def _ptr_all() -> list[str]:
    """``ptr.__all__``, read from ``ptr/__init__.py`` without importing it."""
    tree = ast.parse((ROOT / "ptr" / "__init__.py").read_text(encoding="utf-8"))
    return _declared_all(tree) or []


def _ptr_exports() -> dict[str, str]:
    """``name -> defining module`` for the names ``ptr/__init__.py`` imports."""
    tree = ast.parse((ROOT / "ptr" / "__init__.py").read_text(encoding="utf-8"))
    found = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module:
            for alias in node.names:
                found[alias.asname or alias.name] = node.module
    return found


def missing_docstrings() -> tuple[list[str], list[str]]:
    """``(missing, advice)``: public names lacking a docstring (these fail the
    check), and public methods of public classes lacking one (advice)."""
    missing: list[str] = []
    advice: list[str] = []
    definitions: dict[str, dict[str, Definition]] = {}
    for package in CHECKED:
        for dotted, path in _modules(package):
            m, a, defs = _scan(dotted, path)
            missing += m
            advice += a
            definitions[dotted] = defs
    exports = _ptr_exports()
    for name in _ptr_all():
        module = exports.get(name, "ptr")
        node = definitions.get(module, {}).get(name)
        if node is None:
            missing.append(f"ptr.{name} (in ptr.__all__ but not defined in a module of ptr/)")
        elif not ast.get_docstring(node) and f"{module}.{name}" not in missing:
            missing.append(f"{module}.{name}")
    return sorted(set(missing)), sorted(set(advice))


def documented_modules() -> list[str]:
    """The module specifications handed to pdoc: each package of
    ``DOCUMENTED``, plus its public modules by name when the package sets
    ``__all__`` (pdoc then leaves out the submodules that ``__all__`` does not
    list, as ``ptr``'s does not)."""
    specs = []
    for package in DOCUMENTED:
        specs.append(package)
        init = ast.parse((ROOT / package / "__init__.py").read_text(encoding="utf-8"))
        if _declared_all(init) is not None:
            specs += [dotted for dotted, path in _modules(package) if path.stem != "__init__" and _public(path.stem)]
    return specs


def build(out: Path) -> list[str]:
    """Render the reference into ``out`` with pdoc; return pdoc's warnings."""
    try:
        import pdoc  # the docs extra: pip install -e ".[docs]"
        import pdoc.render
    except ImportError:
        raise SystemExit(
            "docs/build_api.py: pdoc is not installed in this environment. It comes from the project's "
            'docs extra ([project.optional-dependencies] docs = ["pdoc>=14"]): pip install -e ".[docs]"'
        ) from None

    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    out = Path(out)
    if out.resolve() == (ROOT / "docs" / "_build").resolve() and out.is_dir():
        shutil.rmtree(out)  # no stale pages of removed modules
    pdoc.render.configure(**PDOC_OPTIONS)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*documented_modules(), output_directory=out)
    # Only pdoc's own warnings count; libraries imported on the way (JAX,
    # CVXPY, Dask) may warn about their own affairs.
    messages = [str(w.message) for w in caught if "pdoc" in (w.filename or "")]
    return sorted({m for m in messages if not _known_pdoc_bug(m)})


# pdoc cannot resolve the postponed annotations of a NamedTuple's generated
# __new__ once the class is re-exported from another module (ptr.Guess,
# ptr.Variables): https://github.com/mitmproxy/pdoc/issues/765 (open). The
# signature is still rendered, with the annotations as written.
_NAMEDTUPLE_FORWARD_REF = re.compile(r"Error parsing type annotation .* for ([\w.]+)\.__init__\. Import of ")


def _known_pdoc_bug(message: str) -> bool:
    """Whether a pdoc warning is pdoc issue #765 about a NamedTuple (only those)."""
    match = _NAMEDTUPLE_FORWARD_REF.match(message)
    if not match:
        return False
    module, _, name = match.group(1).rpartition(".")
    try:
        obj = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return False
    return isinstance(obj, type) and issubclass(obj, tuple) and hasattr(obj, "_fields")


def main(argv: list[str] | None = None) -> int:
    """Command line: check the docstrings, then build (exit 1 on any problem)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "_build", help="output folder")
    parser.add_argument("--check-only", action="store_true", help="check the docstrings, do not build")
    args = parser.parse_args(argv)
    missing, advice = missing_docstrings()
    if advice:
        print(f"advice: {len(advice)} public methods without a docstring:", *advice, sep="\n  ")
    if missing:
        print(f"error: {len(missing)} public names without a docstring:", *missing, sep="\n  ", file=sys.stderr)
        return 1
    print("docstrings: every public name of ptr/ and problems/monitoring/ has one")
    if args.check_only:
        return 0
    problems = build(args.out)
    if problems:
        print(f"error: pdoc warned {len(problems)} times:", *problems, sep="\n  ", file=sys.stderr)
        return 1
    print(f"API reference: {args.out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
