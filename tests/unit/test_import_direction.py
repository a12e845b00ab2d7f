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
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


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
