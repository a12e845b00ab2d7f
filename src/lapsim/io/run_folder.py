"""An output folder that always holds one whole run.

A run writes into a new temporary folder beside its target and moves it into place only when
everything is written (:meth:`RunFolder.commit`): a run that fails, is interrupted or is killed
leaves the target as it was. A target that already holds a lapsim run (it carries the manifest
:data:`MANIFEST`, which lists every file of that run) is replaced whole; the files of the old
run are then deleted, and nothing else. A non-empty folder without a manifest, or a lapsim run
folder holding files that its manifest does not list, is refused before any work, and nothing
in it is touched. Two runs with the same target cannot write at once: the second fails at once
(:class:`OutputFolderError`), while the first holds a lock beside the target.

A run that can be resumed (``RunFolder(..., resume=STATE)``, where ``STATE`` is the name of the
file in which it keeps what it has done so far) finds what an earlier run left
(:attr:`RunFolder.earlier`): the temporary folder of a killed run that holds ``STATE`` is taken
over as this run's own (with ``STATE`` and nothing else of it kept), else the lapsim run in the
target if its manifest lists ``STATE`` (an interrupted run, committed). Either way the new run
ends as one whole run, moved into place by :meth:`RunFolder.commit`; a killed run's folder
taken over and not committed (the run failed, or refused to resume) is left as it was found,
with its state, for the next try.

>>> import pathlib, tempfile
>>> target = pathlib.Path(tempfile.mkdtemp()) / "run"
>>> with RunFolder(target, command="doctest") as folder:
...     _ = (folder.path / "result.txt").write_text("42")
...     folder.commit()
>>> sorted(p.name for p in target.iterdir())
['lapsim-run.json', 'result.txt']
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import json
import logging
import os
import shutil
import stat
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any

from lapsim.errors import LapsimError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock, the rest holds
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

#: The manifest that marks a folder as a lapsim run and lists its files.
MANIFEST = "lapsim-run.json"
#: Format of the manifest.
MANIFEST_FORMAT = 1
#: A temporary folder holds this file until it is committed.
PARTIAL_MARKER = ".lapsim-partial"
#: Most files a run folder lists (a sanity limit on a manifest read back).
MAX_FILES = 10_000


class OutputFolderError(LapsimError):
    """An output folder cannot be used (names the folder and what is wrong)."""


def _tmp_prefix(target: Path) -> str:
    return f".{target.name}.lapsim-tmp-"


def _old_prefix(target: Path) -> str:
    return f".{target.name}.lapsim-old-"


def _lock_path(target: Path) -> Path:
    return target.parent / f".{target.name}.lapsim-lock"


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of a lapsim run folder, or None if ``folder`` carries none (or not ours)."""
    path = folder / MANIFEST
    try:
        if not path.is_file() or path.stat().st_size > 10_000_000:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("lapsim_run") != MANIFEST_FORMAT:
        return None
    files = data.get("files")
    if not isinstance(files, list) or len(files) > MAX_FILES:
        return None
    if not all(isinstance(f, str) and _is_relative(f) for f in files):
        return None
    return data


def _is_relative(name: str) -> bool:
    parts = Path(name).parts
    return bool(parts) and not Path(name).is_absolute() and ".." not in parts


def _files_under(folder: Path) -> list[str]:
    """Every file (and symlink) below ``folder``, as paths relative to it, sorted."""
    out = []
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for name in files:
            out.append((rel / name).as_posix())
        for name in dirs:
            if (Path(root) / name).is_symlink():
                out.append((rel / name).as_posix())
    return sorted(out)


def check_target(out: str | os.PathLike[str]) -> Path:
    """Check that ``out`` can take a run, before any work; return it with symlinks resolved.

    Raises :class:`OutputFolderError` for an empty path, an existing file, a path under a
    file, a read-only folder (or nearest existing parent), a non-empty folder that is not a
    lapsim run, and a lapsim run folder holding files that its manifest does not list.
    """
    shown = os.fspath(out)
    if not isinstance(shown, str) or not shown.strip():
        raise OutputFolderError("--out is empty: give the folder to write the results in")
    if "\x00" in shown:
        raise OutputFolderError(f"--out {shown!r}: a path cannot hold a NUL character")
    target = Path(os.path.realpath(os.path.expanduser(shown)))
    if target == Path(target.anchor):
        raise OutputFolderError(f"--out {shown}: the root folder cannot hold a run")
    if target.exists() and not target.is_dir():
        raise OutputFolderError(f"--out {shown}: is a file, not a folder")
    ancestor = target.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputFolderError(f"--out {shown}: {ancestor} is a file, not a folder")
    if ancestor == target.parent:
        _check_writable(ancestor, f"--out {shown}: its folder {ancestor}")
    else:
        _check_writable(ancestor, f"--out {shown}: cannot create folders in {ancestor}")
    if target.is_dir():
        _check_writable(target, f"--out {shown}")
        _check_replaceable(target, shown)
    return target


def _check_writable(folder: Path, what: str) -> None:
    try:
        mode = folder.stat().st_mode
    except OSError as exc:
        raise OutputFolderError(f"{what}: {exc.strerror}") from None
    # the owner's write bit: a folder made read-only is refused even for root, who could write
    if not mode & stat.S_IWUSR or not os.access(folder, os.W_OK | os.X_OK):
        raise OutputFolderError(f"{what} is read-only (mode {stat.S_IMODE(mode):o})")


def _check_replaceable(target: Path, shown: str) -> None:
    try:
        with os.scandir(target) as entries:
            top = sorted(entry.name for _, entry in zip(range(4), entries, strict=False))
    except OSError as exc:
        raise OutputFolderError(f"--out {shown}: cannot read the folder: {exc.strerror}") from None
    if not top:
        return
    manifest = read_manifest(target)
    if manifest is None:  # not ours: look no further (it may be a home folder)
        listed = ", ".join(top[:3]) + (", ..." if len(top) > 3 else "")
        raise OutputFolderError(
            f"--out {shown}: the folder is not empty and holds no lapsim run (no {MANIFEST}; "
            f"it holds {listed}); lapsim replaces only its own runs: give a new or empty folder"
        )
    try:
        present = _files_under(target)
    except OSError as exc:
        raise OutputFolderError(f"--out {shown}: cannot read the folder: {exc.strerror}") from None
    foreign = sorted(set(present) - set(manifest["files"]) - {MANIFEST})
    if foreign:
        listed = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise OutputFolderError(
            f"--out {shown}: the lapsim run there also holds files it did not write ({listed}); "
            "move them away or give another folder"
        )


class RunFolder:
    """The output folder of one run: write into :attr:`path`, then :meth:`commit`.

    Parameters
    ----------
    out : path-like
        The target folder, as the user gave it (named so in every message).
    command : str
        What ran (recorded in the manifest).
    argv : list of str, optional
        The command line (recorded in the manifest).

    resume : str, optional
        The name of the file in which a resumable run keeps its state: see the module's text
        and :attr:`earlier`.

    Entering the block checks the target (:func:`check_target`), takes the lock beside it,
    removes what killed runs left there (their temporary folders, which carry
    :data:`PARTIAL_MARKER`; with ``resume``, the newest that holds the state file is taken
    over instead) and creates the temporary folder. Leaving it without a commit removes the
    temporary folder, the lock, and the parent folders the block created.
    """

    def __init__(
        self,
        out: str | os.PathLike[str],
        *,
        command: str,
        argv: list[str] | None = None,
        resume: str | None = None,
    ):
        self.shown = os.fspath(out)
        self.command = command
        self.argv = list(argv or [])
        self.resume = resume
        self.target = Path()
        self._tmp: Path | None = None
        self._lock_fd: int | None = None
        self._created: list[Path] = []
        self.committed = False
        #: With ``resume``: the earlier run's state file (in the killed run's folder, now this
        #: run's, or in the target), or None when there is none.
        self.earlier: Path | None = None
        #: Where :attr:`earlier` came from: ``"killed"`` (a killed run's temporary folder) or
        #: ``"target"`` (the run in the target), or ``""``.
        self.earlier_from = ""

    @property
    def path(self) -> Path:
        """The temporary folder to write the run's files in."""
        if self._tmp is None:
            raise RuntimeError("RunFolder.path is only valid inside its with-block")
        return self._tmp

    def __enter__(self) -> RunFolder:
        self.target = check_target(self.shown)
        try:
            self._make_parents()
            self._lock()
            adopted = self._killed_state() if self.resume else None
            self._remove_stale(keep=adopted)
            if adopted is not None:
                self._tmp = adopted
                self._keep_only(adopted, {self.resume or "", PARTIAL_MARKER})
                self.earlier, self.earlier_from = adopted / (self.resume or ""), "killed"
            else:
                self._tmp = Path(
                    tempfile.mkdtemp(prefix=_tmp_prefix(self.target), dir=self.target.parent)
                )
                if self.resume and self.target.is_dir():
                    manifest = read_manifest(self.target)
                    if manifest is not None and self.resume in manifest["files"]:
                        self.earlier, self.earlier_from = self.target / self.resume, "target"
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self._tmp, 0o777 & ~umask)  # mkdtemp makes 0700; a result folder is not
            (self._tmp / PARTIAL_MARKER).write_text(f"pid {os.getpid()}\n", encoding="utf-8")
        except BaseException:
            self._cleanup()
            raise
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._cleanup()
        if isinstance(exc, OSError) and not isinstance(exc, LapsimError):
            name = None if exc.filename is None else os.fspath(exc.filename)
            if name is None or self._tmp_prefix_in(name):  # a write of this run's: say where
                raise self._os_error(exc, name) from None

    def _os_error(self, exc: OSError, name: str | None) -> OutputFolderError:
        """An OSError while writing, named by the file's place in the target, not the
        temporary folder."""
        where = self.shown
        if name is not None:
            rel = Path(name).relative_to(self.target.parent).parts[1:]
            rel = tuple(p for p in rel if not p.startswith("."))
            where = os.path.join(self.shown, *rel) if rel else self.shown
        return OutputFolderError(f"cannot write {where}: {exc.strerror or exc}")

    def _tmp_prefix_in(self, name: str) -> bool:
        return str(name).startswith(str(self.target.parent / _tmp_prefix(self.target)))

    def _make_parents(self) -> None:
        missing = []
        folder = self.target.parent
        while not folder.exists():
            missing.append(folder)
            folder = folder.parent
        for folder in reversed(missing):
            folder.mkdir()
            self._created.append(folder)

    def _lock(self) -> None:
        if fcntl is None:  # pragma: no cover
            return
        path = _lock_path(self.target)
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES):
                    raise OutputFolderError(
                        f"--out {self.shown}: another lapsim run is writing to this folder "
                        f"(lock {path.name}); wait for it to finish or give another folder"
                    ) from None
                raise
            # the lock file may have been removed by the run that held it: lock the live file
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._lock_fd = fd
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                return
            os.close(fd)

    def _unlock(self) -> None:
        if self._lock_fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(_lock_path(self.target))
        os.close(self._lock_fd)  # closing releases the lock
        self._lock_fd = None

    def _killed_state(self) -> Path | None:
        """The newest temporary folder of a killed run on this target that holds the state
        file :attr:`resume` (we hold the lock, so no live run owns it), or None."""
        found: list[tuple[float, Path]] = []
        for folder in self.target.parent.glob(f"{_tmp_prefix(self.target)}*"):
            state = folder / (self.resume or "")
            if folder.is_dir() and not folder.is_symlink() and (folder / PARTIAL_MARKER).exists():
                with contextlib.suppress(OSError):
                    if state.is_file() and not state.is_symlink():
                        found.append((state.stat().st_mtime, folder))
        return max(found)[1] if found else None

    @staticmethod
    def _keep_only(folder: Path, names: set[str]) -> None:
        """Empty a killed run's temporary folder (lapsim's own) but for ``names``."""
        for name in _files_under(folder):
            if name not in names:
                path = folder / name
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path, ignore_errors=True)
                else:
                    with contextlib.suppress(OSError):
                        path.unlink()
        for root, _dirs, _files in sorted(os.walk(folder), key=lambda w: -len(w[0])):
            if Path(root) != folder:
                with contextlib.suppress(OSError):
                    Path(root).rmdir()

    def _remove_stale(self, keep: Path | None = None) -> None:
        """Temporary and old folders of killed runs on this target (we hold its lock, so no
        live run owns them), but for ``keep``."""
        for prefix in (_tmp_prefix(self.target), _old_prefix(self.target)):
            for folder in self.target.parent.glob(f"{prefix}*"):
                if folder == keep:
                    continue
                if folder.is_dir() and not folder.is_symlink():
                    if (folder / PARTIAL_MARKER).exists():
                        shutil.rmtree(folder, ignore_errors=True)
                    elif read_manifest(folder) is not None:
                        _remove_run(folder)

    def commit(self, status: str = "complete", **info: Any) -> None:
        """Write the manifest and move the run into place (replacing the lapsim run there)."""
        tmp = self.path
        (tmp / PARTIAL_MARKER).unlink()
        files = [f for f in _files_under(tmp) if f != MANIFEST]
        manifest = {
            "lapsim_run": MANIFEST_FORMAT,
            "lapsim_version": _version(),
            "command": self.command,
            "argv": self.argv,
            "status": status,
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "files": files,
            **info,
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        _fsync_tree(tmp)
        old: Path | None = None
        if self.target.exists():
            _check_replaceable(self.target, self.shown)  # nothing new appeared since the check
            try:
                os.rename(tmp, self.target)  # an empty folder is replaced in one step
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
                old = Path(
                    tempfile.mkdtemp(prefix=_old_prefix(self.target), dir=self.target.parent)
                )
                os.rename(self.target, old / "run")
                os.rename(tmp, self.target)
        else:
            os.rename(tmp, self.target)
        self._tmp = None
        self.committed = True
        self._created.clear()
        if old is not None:
            _remove_run(old / "run")
            with contextlib.suppress(OSError):
                old.rmdir()

    def _cleanup(self) -> None:
        if self._tmp is not None:
            if self.earlier_from == "killed":
                # a killed run's folder taken over and not committed: left for the next
                # resume, holding what both runs did
                self._keep_only(self._tmp, {self.resume or "", PARTIAL_MARKER})
            else:
                shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None
        self._unlock()
        for folder in reversed(self._created):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if still empty
        self._created.clear()


def _remove_run(folder: Path) -> None:
    """Delete a lapsim run folder: the files its manifest lists, then the folders they leave
    empty; anything else stays, with a warning."""
    manifest = read_manifest(folder)
    if manifest is None:
        log.warning("left %s in place: it holds no lapsim manifest", folder)
        return
    for name in [*manifest["files"], MANIFEST]:
        path = folder / name
        with contextlib.suppress(FileNotFoundError, IsADirectoryError, NotADirectoryError):
            path.unlink()
    for root, _dirs, _files in sorted(os.walk(folder), key=lambda w: -len(w[0])):
        with contextlib.suppress(OSError):
            Path(root).rmdir()
    if folder.exists():
        log.warning("left %s in place: it holds files the old run did not list", folder)


def _fsync_tree(folder: Path) -> None:
    """Flush the run's files to disk before it is moved into place."""
    for root, _dirs, files in os.walk(folder):
        for name in files:
            with contextlib.suppress(OSError):
                fd = os.open(os.path.join(root, name), os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)


def _version() -> str:
    from lapsim import __version__

    return __version__
