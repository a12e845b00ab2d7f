"""The command line's input cache (lapsim.io.input_cache) is safe to keep: an edited file is
never read stale, a folder that cannot be written only skips the cache, its eviction removes
only its own entries, and a run never reads an entry another run is writing."""

from __future__ import annotations

import os
import pathlib
import pickle
import re
import subprocess
import sys
import textwrap

import pytest

from lapsim.io import input_cache
from lapsim.io.track_catalog import load_track, track_file
from lapsim.io.vehicle_files import load_vehicle, vehicle_source
from tests.unit.io.test_input_cache import entries, same_value


def rewrite_keeping_stamp(path: pathlib.Path, old: str, new: str) -> None:
    """Replace ``old`` by ``new`` (of the same length) in ``path``, then give the file back its
    size and modification time: only its bytes tell the edit."""
    assert len(old) == len(new)
    info = path.stat()
    text = path.read_text()
    assert text.count(old) >= 1
    path.write_text(text.replace(old, new))
    os.utime(path, ns=(info.st_atime_ns, info.st_mtime_ns))
    assert path.stat().st_size == info.st_size and path.stat().st_mtime_ns == info.st_mtime_ns


def test_an_edited_car_file_is_never_read_stale(folder, tmp_path):
    car = tmp_path / "car.toml"
    text = vehicle_source("fsae")[0]
    mass_line = next(line for line in text.splitlines() if line.startswith("mass ="))
    digit = re.search(r"\d(?=\D*$)", mass_line)  # the number's last digit: one more kg
    assert digit is not None
    edited = mass_line[: digit.start()] + str((int(digit[0]) + 1) % 10) + mass_line[digit.end() :]
    car.write_text(text)
    first = input_cache.vehicle(str(car))
    assert input_cache.vehicle(str(car)) == first  # kept
    rewrite_keeping_stamp(car, mass_line, edited)
    again = input_cache.vehicle(str(car))
    assert again == load_vehicle(str(car)) and again.mass != first.mass
    assert len(entries(folder, "car")) == 2


def test_an_edited_track_file_is_never_read_stale(folder, tmp_path):
    path = tmp_path / "oval.csv"
    path.write_bytes(track_file("oval").read_bytes())
    first = input_cache.track(str(path), 3.0)
    rewrite_keeping_stamp(path, "82.67,29.54", "82.97,29.54")
    again = input_cache.track(str(path), 3.0)
    same_value(again, load_track(str(path), step=3.0))
    assert again.length != first.length
    assert len(entries(folder, "track")) == 2


@pytest.mark.parametrize("case", ["under a file", "entry is a folder", "no folder"])
def test_a_cache_folder_that_cannot_be_written_only_skips_the_cache(tmp_path, monkeypatch, case):
    """As root no permission bit stops a write, so the folder is made unwritable by what is in
    the way: a file where the folder would be made, or a folder where each entry would go."""
    blocker = tmp_path / "a-file"
    blocker.write_text("not lapsim's")
    where = {"under a file": blocker / "inputs", "entry is a folder": tmp_path / "inputs"}
    monkeypatch.setattr(input_cache, "_folder", lambda: where.get(case))
    monkeypatch.setattr(input_cache, "_UNPACKED", {})
    if case == "entry is a folder":
        real = input_cache._entry_name

        def name_made_a_folder(kind: str, key: str) -> str:
            name = real(kind, key)
            (tmp_path / "inputs" / name).mkdir(parents=True, exist_ok=True)
            return name

        monkeypatch.setattr(input_cache, "_entry_name", name_made_a_folder)
    for _ in range(2):
        assert input_cache.vehicle("fsae") == load_vehicle("fsae")
        same_value(input_cache.track("oval", 3.0), load_track("oval", step=3.0))
    assert blocker.read_text() == "not lapsim's"
    if case == "entry is a folder":
        inside = sorted(p.name for p in (tmp_path / "inputs").iterdir())
        assert all(input_cache._ENTRY_NAME.fullmatch(n) for n in inside)  # no temporary left
        assert all((tmp_path / "inputs" / n).is_dir() for n in inside)


def test_eviction_removes_only_the_entries_it_wrote(folder, tmp_path, monkeypatch):
    monkeypatch.setattr(input_cache, "MAX_ENTRIES", 1)
    folder.mkdir()
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me")
    foreign = {
        "car-notes.pickle": b"a user's file",
        "car-0123.pickle": b"short key",
        f"car-{'A' * 32}.pickle": b"upper case",
        f"track-{'0' * 32}.pickle.bak": b"a backup",
        f"bike-{'0' * 32}.pickle": b"another kind",
        "README": b"hello",
    }
    for name, data in foreign.items():
        (folder / name).write_bytes(data)
        os.utime(folder / name, ns=(0, 0))  # the oldest in the folder
    link = folder / f"car-{'1' * 32}.pickle"
    link.symlink_to(outside)
    os.utime(link, ns=(0, 0), follow_symlinks=False)
    subfolder = folder / f"car-{'2' * 32}.pickle"
    subfolder.mkdir()
    for mass in (1000, 1100, 1200):
        input_cache.vehicle("subaru-wrx-sti-2010", [f"mass={mass}kg"])
    ours = [n for n in entries(folder, "car") if input_cache._ENTRY_NAME.fullmatch(n)]
    assert len([n for n in ours if (folder / n).is_file() and not (folder / n).is_symlink()]) == 1
    for name, data in foreign.items():
        assert (folder / name).read_bytes() == data
    assert link.is_symlink() and outside.read_text() == "keep me"
    assert subfolder.is_dir()


def test_a_run_reading_while_another_writes_reads_the_old_entry_or_the_whole_new_one(
    folder, monkeypatch
):
    entry = folder / input_cache._entry_name("track", "a" * 64)
    old, new = {"value": "old"}, {"value": "new " * 10_000}
    input_cache._write_entry(entry, old)
    seen = []
    write_bytes = pathlib.Path.write_bytes

    def halfway(self: pathlib.Path, data: bytes) -> int:
        """Write half, look at the entry as another run would, write the rest."""
        with self.open("wb") as handle:
            handle.write(data[: len(data) // 2])
            handle.flush()
            seen.append(input_cache._read_entry(entry))
            handle.write(data[len(data) // 2 :])
        return len(data)

    monkeypatch.setattr(pathlib.Path, "write_bytes", halfway)
    input_cache._write_entry(entry, new)
    monkeypatch.setattr(pathlib.Path, "write_bytes", write_bytes)
    assert seen == [old]
    assert input_cache._read_entry(entry) == new
    assert sorted(p.name for p in folder.iterdir()) == [entry.name]  # no temporary left


_RACER = textwrap.dedent(
    """
    import dataclasses, pathlib, sys
    import numpy as np
    from lapsim.io import input_cache
    from lapsim.io.track_catalog import load_track

    input_cache._folder = lambda: pathlib.Path(sys.argv[1])
    input_cache.MAX_ENTRIES = 2

    def same(a, b):
        if isinstance(a, np.ndarray):
            return a.dtype == b.dtype and np.array_equal(a, b)
        if dataclasses.is_dataclass(a):
            return all(same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
        return a == b

    steps = [2.0, 2.5, 3.0, 3.5]
    reference = {step: load_track("oval", step=step) for step in steps}
    for _ in range(int(sys.argv[2])):
        for step in steps:
            assert same(input_cache.track("oval", step), reference[step]), step
    print("ok")
    """
)


def test_two_runs_at_once_read_only_whole_entries(tmp_path):
    """Two processes load four tracks over and over into one folder kept to two entries, so
    that each writes, reads and removes entries while the other does: every track either one
    reads is the one it would build, and no temporary file is left."""
    where = tmp_path / "inputs"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    runs = [
        subprocess.Popen(
            [sys.executable, "-c", _RACER, str(where), "6"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for _ in range(2)
    ]
    for run in runs:
        out, err = run.communicate(timeout=300)
        assert run.returncode == 0 and out.strip() == "ok", err
    names = sorted(p.name for p in where.iterdir())
    assert 1 <= len(names) <= 2 and all(input_cache._ENTRY_NAME.fullmatch(n) for n in names)
    for name in names:
        assert pickle.loads((where / name).read_bytes()) is not None


def test_a_car_is_packed_again_for_another_numba(folder, monkeypatch):
    """A kept car holds its packed form, computed by numba's compiled code: the numba and
    llvmlite this process would import are in its key (found without importing them)."""
    import numba

    stamps = input_cache._compiler_stamps()
    assert stamps[0].startswith(f"numba:{numba.__file__}:") and stamps[1].startswith("llvmlite:")
    first = input_cache.vehicle("fsae")
    assert input_cache.vehicle("fsae") is not first and len(entries(folder, "car")) == 1
    monkeypatch.setattr(input_cache, "_compiler_stamps", lambda: ["numba:elsewhere", *stamps[1:]])
    assert input_cache.vehicle("fsae") == first
    assert len(entries(folder, "car")) == 2  # built and kept under the other numba's key
