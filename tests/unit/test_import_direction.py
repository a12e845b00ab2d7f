"""Imports point one way: the layers of ``src/lapsim`` import only the layers below them.

Read from the source with :mod:`ast` (nothing is imported), so a lazy import inside a function
counts as much as one at the top of a module, and ``if TYPE_CHECKING:`` imports count too.

- ``track/`` (geometry and the Track) knows nothing of the files it is read from: no
  ``lapsim.io``; the readers in ``io/`` build tracks, not the other way round.
- ``vehicle/`` (the car and its physics) knows nothing of what uses it: no ``lapsim.simulate``,
  no ``lapsim.optimize``.
- ``simulate/`` (the lap simulation) knows nothing of the optimizers that call it.
- No racing-line method imports the dispatcher that calls it (``lapsim.optimize.api``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGE = SRC / "lapsim"

#: (package folder, module prefixes it must not import, modules of the folder exempt)
RULES = [
    ("track", ("lapsim.io",), ()),
    ("vehicle", ("lapsim.simulate", "lapsim.optimize"), ()),
    ("simulate", ("lapsim.optimize",), ()),
    ("optimize", ("lapsim.optimize.api",), ("lapsim.optimize.api",)),
]


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, name: str | None = None) -> set[str]:
    """Every module ``path`` (the module ``name``) imports, as absolute names; ``from a import
    b`` gives ``a`` and ``a.b``, since ``b`` may be a module."""
    name = name or module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = imported_from(node, package)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def imported_from(node: ast.ImportFrom, package: str) -> str:
    """The absolute name of the module of ``from ... import`` in ``package``."""
    base = node.module or ""
    if node.level:
        anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
        base = ".".join([*anchor, base] if base else anchor)
    return base


def violations(folder: str, forbidden: tuple[str, ...], exempt: tuple[str, ...]) -> set:
    found = set()
    for path in sorted((PACKAGE / folder).rglob("*.py")):
        name = module_name(path)
        if name in exempt:
            continue
        for imported in imported_modules(path):
            for prefix in forbidden:
                if imported == prefix or imported.startswith(prefix + "."):
                    found.add((name, prefix))
    return found


@pytest.mark.parametrize(("folder", "forbidden", "exempt"), RULES, ids=[r[0] for r in RULES])
def test_imports_point_one_way(folder, forbidden, exempt):
    assert (PACKAGE / folder).is_dir()
    found = violations(folder, forbidden, exempt)
    new = sorted(found)
    assert not new, "imports against the layering: " + ", ".join(f"{m} imports {i}" for m, i in new)


def test_the_checker_sees_every_kind_of_import(tmp_path):
    source = tmp_path / "m.py"
    source.write_text(
        "import lapsim.io.cones as c\n"
        "from .. import io\n"
        "from ..io.text import parse_number\n"
        "from . import geometry\n"
        "if TYPE_CHECKING:\n    from lapsim.simulate.result import LapResult\n"
        "def f():\n    from lapsim.optimize import api\n"
    )
    assert imported_modules(source, "lapsim.track.m") >= {
        "lapsim.io.cones",
        "lapsim.io",
        "lapsim.io.text",
        "lapsim.track.geometry",
        "lapsim.simulate.result",
        "lapsim.optimize.api",
    }
    catalog = imported_modules(PACKAGE / "io" / "track_catalog.py")
    assert {"lapsim.io.track_files", "lapsim.io.cones", "lapsim.track.track"} <= catalog


# -- no import cycles ---------------------------------------------------------------------------


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _run_at_import(body: list[ast.stmt]) -> list[ast.stmt]:
    """The statements of ``body`` that run when the module is imported: the module's own, those
    of its ``if``/``try``/``with`` blocks and class bodies, not those of functions, nor those of
    an ``if TYPE_CHECKING:`` block (whose ``else`` does run)."""
    found: list[ast.stmt] = []
    for node in body:
        found.append(node)
        if isinstance(node, ast.If):
            found += _run_at_import(node.orelse if _is_type_checking(node.test) else node.body)
            if not _is_type_checking(node.test):
                found += _run_at_import(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody):
                found += _run_at_import(block)
            for handler in node.handlers:
                found += _run_at_import(handler.body)
        elif isinstance(node, (ast.With, ast.ClassDef)):
            found += _run_at_import(node.body)
    return found


def import_time_edges(source: str, name: str, is_package: bool, modules: set[str]) -> set[str]:
    """The modules of ``modules`` that the module ``name`` (its ``source``) imports when it is
    imported. ``from a import b`` is an edge to ``a.b`` if that is a module, else to ``a``."""
    package = name if is_package else name.rpartition(".")[0]
    edges: set[str] = set()
    for node in _run_at_import(ast.parse(source).body):
        if isinstance(node, ast.Import):
            edges.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = imported_from(node, package)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                edges.add(sub if sub in modules else base)
    return edges & modules - {name}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module of ``graph`` (module -> the
    modules it imports), each sorted: every group is at least one import cycle (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                group.append(top)
                if top == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(groups)


def package_graph() -> dict[str, set[str]]:
    """lapsim's import-time imports among its own modules."""
    paths = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
    modules = set(paths)
    return {
        name: import_time_edges(
            path.read_text(encoding="utf-8"), name, path.name == "__init__.py", modules
        )
        for name, path in paths.items()
    }


def test_no_import_cycles_in_the_package():
    cycles = import_cycles(package_graph())
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_finder_sees_cycles_through_from_imports_and_skips_lazy_ones():
    modules = {"p", "p.a", "p.b", "p.c", "p.d"}
    sources = {
        "p.a": "from p import b\n",  # p.b is a module: an edge to it
        "p.b": "from p.c import thing\nif TYPE_CHECKING:\n    import p.d\n",
        "p.c": "import p.a\n",  # closes p.a -> p.b -> p.c -> p.a
        "p.d": "def f():\n    import p.a\nclass K:\n    from p import VERSION\n",
    }
    graph = {n: import_time_edges(s, n, False, modules) for n, s in sources.items()}
    assert graph == {"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a"}, "p.d": {"p"}}
    assert import_cycles(graph) == [["p.a", "p.b", "p.c"]]
    graph["p.c"] = set()
    assert import_cycles(graph) == []
