"""An output folder always holds one whole run, and lapsim never deletes what it did not write."""

from __future__ import annotations

import json
import os
import stat

import pytest

from lapsim.io.run_folder import MANIFEST, OutputFolderError, RunFolder, check_target


def write_run(target, files: dict[str, str], command: str = "test") -> None:
    with RunFolder(target, command=command) as folder:
        for name, text in files.items():
            path = folder.path / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        folder.commit()


def contents(folder) -> dict[str, str]:
    return {
        p.relative_to(folder).as_posix(): p.read_text()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_a_run_appears_whole_with_its_manifest(tmp_path):
    target = tmp_path / "runs" / "one"
    write_run(target, {"a.csv": "1", "sub/b.json": "{}"})
    manifest = json.loads((target / MANIFEST).read_text())
    assert manifest["files"] == ["a.csv", "sub/b.json"]
    assert manifest["status"] == "complete" and manifest["command"] == "test"
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["one"]  # no lock, no temp
    assert stat.S_IMODE(target.stat().st_mode) == 0o777 & ~_umask()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_new_run_replaces_the_old_one_whole(tmp_path):
    target = tmp_path / "run"
    write_run(target, {"line.csv": "old line", "lap.csv": "old lap"})
    write_run(target, {"lap.csv": "new lap"})
    assert contents(target) == {"lap.csv": "new lap", MANIFEST: (target / MANIFEST).read_text()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_failed_run_leaves_the_previous_one_untouched(tmp_path):
    target = tmp_path / "run"
    write_run(target, {"lap.csv": "good"})
    before = contents(target)
    with pytest.raises(RuntimeError, match="boom"), RunFolder(target, command="t") as folder:
        (folder.path / "lap.csv").write_text("half")
        raise RuntimeError("boom")
    assert contents(target) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_run_that_never_commits_leaves_nothing_not_even_its_parents(tmp_path):
    target = tmp_path / "a" / "b" / "run"
    with pytest.raises(KeyboardInterrupt), RunFolder(target, command="t") as folder:
        (folder.path / "x").write_text("x")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["notes.txt", "sub/mine.csv"])
def test_a_folder_with_files_lapsim_did_not_write_is_refused_and_untouched(tmp_path, name):
    target = tmp_path / "run"
    write_run(target, {"lap.csv": "x", "sub/a.csv": "y"})
    (target / name).parent.mkdir(exist_ok=True)
    (target / name).write_text("mine")
    before = contents(target)
    with pytest.raises(OutputFolderError, match=name.split("/")[-1]):
        write_run(target, {"lap.csv": "new"})
    assert contents(target) == before


def test_a_non_empty_folder_without_manifest_is_refused_and_untouched(tmp_path):
    (tmp_path / "thesis.tex").write_text("years of work")
    with pytest.raises(OutputFolderError, match=r"not empty and holds no lapsim run.*thesis"):
        write_run(tmp_path, {"lap.csv": "x"})
    assert contents(tmp_path) == {"thesis.tex": "years of work"}


def test_a_manifest_that_is_not_lapsims_does_not_count(tmp_path):
    (tmp_path / MANIFEST).write_text(json.dumps({"files": []}))
    with pytest.raises(OutputFolderError, match="holds no lapsim run"):
        check_target(tmp_path)


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda p: "", "empty"),
        (lambda p: "   ", "empty"),
        (lambda p: (p / "f").write_text("x") and str(p / "f"), "is a file"),
        (lambda p: (p / "f").write_text("x") and str(p / "f" / "run"), "is a file"),
        (lambda p: "/", "root"),
    ],
)
def test_unusable_targets_are_refused_before_any_work(tmp_path, make, needle):
    with pytest.raises(OutputFolderError, match=needle):
        check_target(make(tmp_path))


def test_a_read_only_folder_is_refused_even_for_root(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputFolderError, match="read-only"):
            check_target(ro)
        with pytest.raises(OutputFolderError, match="read-only"):
            check_target(ro / "run")
    finally:
        ro.chmod(0o755)


def test_a_symlink_target_writes_through_the_link(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    write_run(link, {"a": "1"})
    assert link.is_symlink() and (real / "a").read_text() == "1"


def test_a_second_run_on_the_same_folder_fails_at_once(tmp_path):
    target = tmp_path / "run"
    with RunFolder(target, command="first") as first:
        with pytest.raises(OutputFolderError, match="another lapsim run is writing"):
            RunFolder(target, command="second").__enter__()
        (first.path / "a").write_text("1")
        first.commit()
    assert contents(target)["a"] == "1"
    write_run(target, {"a": "2"})  # the lock is free again
    assert contents(target)["a"] == "2"


def test_what_a_killed_run_left_is_cleaned_by_the_next(tmp_path):
    target = tmp_path / "run"
    folder = RunFolder(target, command="killed")
    folder.__enter__()
    (folder.path / "half.csv").write_text("x")
    stray = folder.path
    folder._unlock()  # as if the process died: the kernel drops its lock, the folder stays
    assert stray.exists()
    write_run(target, {"a": "1"})
    assert not stray.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_an_os_error_names_the_users_path_not_the_temporary_one(tmp_path):
    target = tmp_path / "run"
    with pytest.raises(OutputFolderError) as info, RunFolder(target, command="t") as folder:
        raise PermissionError(13, "Permission denied", str(folder.path / "lap.csv"))
    assert str(info.value) == f"cannot write {target / 'lap.csv'}: Permission denied"
    assert not target.exists()


def test_an_os_error_about_another_file_is_not_called_a_write_of_the_run(tmp_path):
    with pytest.raises(FileNotFoundError), RunFolder(tmp_path / "run", command="t"):
        raise FileNotFoundError(2, "No such file or directory", str(tmp_path / "track.csv"))
    assert not (tmp_path / "run").exists()
