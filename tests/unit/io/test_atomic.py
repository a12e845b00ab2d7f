"""Atomic writes: the old file or the whole new one, and errors that name the real file."""

from __future__ import annotations

import errno

import pytest

from lapsim.io.atomic import atomic_path


def test_a_failed_write_keeps_the_old_file_and_names_it(tmp_path):
    target = tmp_path / "lap.csv"
    target.write_text("old")
    with pytest.raises(OSError) as info, atomic_path(target) as tmp:
        tmp.write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
    assert info.value.filename == str(target) and info.value.errno == errno.ENOSPC
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["lap.csv"]  # no temporary file left


def test_an_error_about_another_file_is_left_as_it_is(tmp_path):
    with pytest.raises(FileNotFoundError) as info, atomic_path(tmp_path / "a.csv"):
        open(tmp_path / "missing" / "b.csv")  # noqa: SIM115
    assert info.value.filename == str(tmp_path / "missing" / "b.csv")
