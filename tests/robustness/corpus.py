"""A corpus of malformed and hostile inputs for the command line, written by code.

Each :class:`Case` is one run of ``python -m lapsim ...`` that must be refused: exit code 2,
one line on stderr starting with ``error:`` that contains every string in ``expect`` (the file
and, where it applies, the row or field), no traceback, nothing left where ``--out`` points,
quickly. The cases come from :mod:`corpus_tracks` (track files and cone maps),
:mod:`corpus_cars` (vehicle files and ``--set`` values) and :mod:`corpus_cli` (line files,
numeric options, ``--out`` targets, ``optimize``).

Write the corpus to a folder to look at it::

    python -m tests.robustness.corpus /tmp/corpus
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

Writer = Callable[[Path], None]

#: A quick valid run that each case spoils in one way (fsg: a 309 m cone course).
BASE = ("simulate", "--track", "fsg", "--car", "fsae", "--no-plots")


@dataclass(frozen=True)
class Case:
    """One refused run.

    Attributes
    ----------
    id : str
        What the case is, ``group-what`` (the pytest id).
    args : tuple of str
        Arguments after ``lapsim``. ``{dir}`` is replaced by the corpus folder and ``{out}``
        by the case's ``--out`` path; ``--out {out}`` is added when no ``--out`` is given.
    expect : tuple of str
        Strings the error line must contain (after the same replacements).
    files : tuple of (str, Writer)
        Files to write, relative to the corpus folder.
    out : str or None
        A prepared ``--out`` target (relative, written by ``files``) whose contents must be
        left untouched; None for a fresh path that must not exist afterwards.
    """

    id: str
    args: tuple[str, ...]
    expect: tuple[str, ...] = ()
    files: tuple[tuple[str, Writer], ...] = field(default=())
    out: str | None = None


# --- writers -------------------------------------------------------------------------------


def text(content: str, encoding: str = "utf-8") -> Writer:
    """A file with this text."""
    return lambda p: p.write_bytes(content.encode(encoding))


def raw(content: bytes) -> Writer:
    """A file with these bytes."""
    return lambda p: p.write_bytes(content)


def sparse(size: int) -> Writer:
    """A file of ``size`` NUL bytes that takes no disk space (for size limits)."""

    def write(p: Path) -> None:
        with p.open("wb") as fh:
            fh.truncate(size)

    return write


def folder(*names: str) -> Writer:
    """A folder, holding small text files with these names."""

    def write(p: Path) -> None:
        p.mkdir(parents=True, exist_ok=True)
        for name in names:
            (p / name).write_text(f"{name}: written by the robustness corpus\n")

    return write


def garbage(n: int, seed: int) -> bytes:
    """``n`` deterministic pseudo-random bytes."""
    state, out = seed or 1, bytearray()
    for _ in range(n):
        state = (1103515245 * state + 12345) & 0x7FFFFFFF
        out.append(state >> 16 & 0xFF)
    return bytes(out)


def case(id: str, args, expect=(), files=(), **kw) -> Case:
    """A Case with lists accepted for the tuples."""
    return Case(id, tuple(args), tuple(expect), tuple(files), **kw)


# --- the corpus --------------------------------------------------------------------------------


def cases() -> list[Case]:
    """Every case of the corpus (ids unique)."""
    from tests.robustness import corpus_cars, corpus_cli, corpus_tracks

    out = corpus_tracks.cases() + corpus_cars.cases() + corpus_cli.cases()
    ids = [c.id for c in out]
    duplicates = {i for i in ids if ids.count(i) > 1}
    if duplicates:
        raise ValueError(f"duplicate case ids: {sorted(duplicates)}")
    return out


def write(root: Path, selected: list[Case] | None = None) -> list[Case]:
    """Write the files of the cases into ``root`` (created); returns the cases."""
    root.mkdir(parents=True, exist_ok=True)
    chosen = cases() if selected is None else selected
    for c in chosen:
        if c.out != "cwd":
            run_folder(c, root).mkdir(parents=True, exist_ok=True)
        for rel, writer in c.files:
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            writer(path)
    return chosen


def command(c: Case, root: Path) -> tuple[list[str], list[str], Path]:
    """(argv after ``lapsim``, expected strings, out path) of a case in ``root``."""
    out = root / c.out if c.out is not None else run_folder(c, root) / "out"

    def fill(s: str) -> str:
        return s.replace("{dir}", str(root)).replace("{out}", str(out))

    argv = [fill(a) for a in c.args]
    if c.args[0] in ("simulate", "optimize") and "--out" not in c.args:
        argv += ["--out", str(out)]
    return argv, [fill(e) for e in c.expect], out


def run_folder(c: Case, root: Path) -> Path:
    """The working folder of a case's run, which must stay empty (the default ``--out`` is
    inside it): ``runs/<id>``, or for ``out="cwd"`` the prepared ``cwd`` folder."""
    return root / "cwd" if c.out == "cwd" else root / "runs" / c.id


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m tests.robustness.corpus FOLDER", file=sys.stderr)
        return 2
    root = Path(argv[0])
    written = write(root)
    with (root / "cases.txt").open("w", encoding="utf-8") as fh:
        for c in written:
            args, _, _ = command(c, root)
            fh.write(f"{c.id}: lapsim {' '.join(args)!a}\n")
    print(f"{len(written)} cases written to {root} (commands in cases.txt)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
