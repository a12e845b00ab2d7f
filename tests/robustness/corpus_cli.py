"""Corpus cases: ``--line`` files, numeric options, ``--out`` targets and ``optimize`` runs.
See :mod:`tests.robustness.corpus`."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

import numpy as np

from tests.robustness.corpus import BASE, Writer, case, folder, garbage, raw, sparse, text

_FSG: np.ndarray | None = None


def fsg_centerline() -> np.ndarray:
    """The fsg reference line at its default step, ``(n, 2)`` (loaded once)."""
    global _FSG
    if _FSG is None:
        import lapsim

        track = lapsim.load_track("fsg")
        _FSG = np.column_stack([track.x, track.y, track.normal])
    return _FSG


def xy_file(transform, header: str = "x_m,y_m") -> Writer:
    """A line file of fsg's centerline points changed by ``transform(points) -> points``."""

    def write(path: Path) -> None:
        data = fsg_centerline()
        pts = transform(data[:, :2].copy(), data[:, 2:])
        body = "\n".join(f"{x:.6f},{y:.6f}" for x, y in pts)
        path.write_text(f"{header}\n{body}\n", encoding="utf-8")

    return write


def _moved(points, normal, i=100, by=5.0):
    points[i] += by * normal[i]
    return points


def _line(id: str, name: str, content, expect=(), track: str = "fsg", **kw):
    writer = content if callable(content) else text(content)
    args = [
        "simulate",
        "--track",
        track,
        "--car",
        "fsae",
        "--no-plots",
        "--line",
        f"{{dir}}/lines/{name}",
    ]
    return case(id, args, (name, *expect), [(f"lines/{name}", writer)], **kw)


def line_cases() -> list:
    monza_raceline = (
        resources.files("lapsim")
        .joinpath("data", "tracks", "racetrack-database", "racelines", "Monza.csv")
        .read_text("utf-8")
    )
    good = "\n".join(["x_m,y_m", "0,0", "1,0", "2,0", "3,0"])
    return [
        _line(
            "line-three-points",
            "three.csv",
            "x_m,y_m\n6,0\n10,0\n14,0\n",
            ["at least 4 points", "got 3"],
        ),
        _line("line-empty", "empty.csv", "", ["empty"]),
        _line("line-no-known-columns", "cols.csv", "a,b\n1,2\n", ["'lambda'", "'x_m'"]),
        _line(
            "line-lambda-out-of-range",
            "lam.csv",
            "lambda\n0.5\n1.5\n0.5\n0.5\n",
            ["line 3", "lambda", "[0, 1]"],
        ),
        _line(
            "line-lambda-count-mismatch",
            "lam10.csv",
            "lambda\n" + "0.5\n" * 10,
            ["10 lambda values"],
        ),
        _line("line-nan", "nan.csv", good.replace("2,0", "nan,0"), ["line 4", "x_m"]),
        _line(
            "line-repeated-point",
            "repeat.csv",
            good.replace("2,0", "1,0"),
            ["lines 3 and 4", "twice in a row"],
        ),
        _line("line-binary", "binary.csv", raw(garbage(300, 31) + b"\0"), ["binary"]),
        _line("line-oversized", "huge.csv", sparse(17 * 2**20), ["larger than"]),
        _line("line-folder", "folder.csv", folder("a.txt"), ["is a folder"]),
        _line(
            "line-far-from-track",
            "far.csv",
            xy_file(lambda p, n: p + 1000.0),
            ["point 1", "outside the track"],
        ),
        _line("line-of-another-track", "monza.csv", monza_raceline, ["outside the track"]),
        _line(
            "line-one-point-off",
            "offpoint.csv",
            xy_file(_moved),
            ["point 101", "outside the track"],
        ),
        _line(
            "line-start-only",
            "start.csv",
            xy_file(lambda p, n: p[:30]),
            ["does not run the whole course"],
        ),
        _line("line-backwards", "backwards.csv", xy_file(lambda p, n: p[::-1]), ["backwards"]),
        _line(
            "line-twice-round",
            "twice.csv",
            xy_file(lambda p, n: np.vstack([p, p + 1e-3])),
            ["2 times"],
        ),
    ]


def _opt(
    id: str, options: list[str], expect=(), track: str = "fsg", command: str = "simulate", **kw
):
    args = [command, "--track", track, "--car", "fsae", "--no-plots", *options]
    if command == "optimize":
        args[1:1] = ["--method", "centerline"]
    return case(id, args, expect, **kw)


def option_cases() -> list:
    return [
        _opt("option-step-not-a-number", ["--step-m", "abc"], ["--step-m", "abc"]),
        _opt("option-step-nan", ["--step-m", "nan"], ["--step-m", "nan"]),
        _opt("option-step-negative", ["--step-m", "-1"], ["--step-m"]),
        _opt("option-step-inf", ["--step-m", "inf"], ["step", "inf"]),
        _opt(
            "option-step-3000-fsg",
            ["--step-m", "3000"],
            ["FSG.yaml", "step of 3000 m", "too large for this track"],
        ),
        _opt(
            "option-step-3000-monza",
            ["--step-m", "3000"],
            ["Monza.csv", "too large"],
            track="Monza",
        ),
        _opt(
            "option-step-50-monza",
            ["--step-m", "50"],
            ["Monza.csv", "too large", "corners"],
            track="Monza",
        ),
        _opt("option-step-1e308", ["--step-m", "1e308"], ["too large"]),
        _opt("option-step-tiny", ["--step-m", "1e-9"], ["stations", "at least"]),
        _opt("option-sectors-zero", ["--sectors", "0"], ["sectors", "got '0'"]),
        _opt("option-sectors-100000", ["--sectors", "100000"], ["sectors", "1000", "100000"]),
        _opt("option-sectors-not-a-number", ["--sectors", "abc"], ["--sectors"]),
        _opt("option-sectors-fraction", ["--sectors", "1.5"], ["--sectors"]),
        _opt("option-unknown-flag", ["--bogus", "1"], ["--bogus"]),
        case("option-missing-car", ["simulate", "--track", "fsg", "--no-plots"], ["--car"]),
        _opt("option-margin-nan", ["--margin-m", "nan"], ["margin", "nan"], command="optimize"),
        _opt("option-margin-inf", ["--margin-m", "inf"], ["margin", "inf"], command="optimize"),
        _opt("option-margin-negative", ["--margin-m", "-1"], ["--margin-m"], command="optimize"),
        _opt(
            "option-margin-not-a-number", ["--margin-m", "abc"], ["--margin-m"], command="optimize"
        ),
        _opt(
            "option-margin-wider-than-track",
            ["--margin-m", "5"],
            ["fsg", "does not fit", "margin"],
            command="optimize",
        ),
        _opt(
            "option-method-unknown",
            ["--method", "fastest"],
            ["--method", "'fastest'"],
            command="optimize",
        ),
        _opt(
            "optimize-step-3000",
            ["--step-m", "3000"],
            ["FSG.yaml", "too large"],
            command="optimize",
        ),
        case(
            "optimize-bad-track-file",
            [
                "optimize",
                "--method",
                "centerline",
                "--track",
                "{dir}/tracks/nan.csv",
                "--car",
                "fsae",
                "--no-plots",
            ],
            ["nan.csv", "row 6"],
        ),
        case(
            "optimize-bad-car-file",
            [
                "optimize",
                "--method",
                "centerline",
                "--track",
                "fsg",
                "--car",
                "{dir}/cars/mass-nan.toml",
                "--no-plots",
            ],
            ["mass-nan.toml", "mass"],
        ),
        case(
            "optimize-car-too-wide",
            [
                "optimize",
                "--method",
                "centerline",
                "--track",
                "fsg",
                "--car",
                "fsae",
                "--set",
                "chassis.width=3.4",
                "--no-plots",
            ],
            ["fsg", "does not fit"],
        ),
        case(
            "cars-show-bad-set",
            ["cars", "--show", "fsae", "--set", "mass=1_000"],
            ["mass=1_000", "'_'"],
        ),
    ]


def _read_only(path: Path) -> None:
    path.mkdir(parents=True, exist_ok=True)
    os.chmod(path, 0o555)


def out_cases() -> list:
    note = text("my notes: not a lapsim run\n")
    return [
        case(
            "out-existing-file",
            [*BASE, "--out", "{dir}/outs/results.txt"],
            ["{dir}/outs/results.txt"],
            [("outs/results.txt", note)],
            out="outs/results.txt",
        ),
        case(
            "out-under-a-file",
            [*BASE, "--out", "{dir}/outs/plain.txt/run"],
            ["{dir}/outs/plain.txt"],
            [("outs/plain.txt", note)],
            out="outs/plain.txt",
        ),
        case(
            "out-read-only-folder",
            [*BASE, "--out", "{dir}/outs/locked/run"],
            ["{dir}/outs/locked"],
            [("outs/locked", _read_only)],
            out="outs/locked",
        ),
        case(
            "out-empty-string",
            [*BASE, "--out", ""],
            ["--out"],
            [("cwd", folder("keep.txt"))],
            out="cwd",
        ),
        case(
            "out-folder-with-other-files",
            [*BASE, "--out", "{dir}/outs/notes"],
            ["{dir}/outs/notes"],
            [("outs/notes", folder("notes.txt"))],
            out="outs/notes",
        ),
    ]


def cases() -> list:
    return line_cases() + option_cases() + out_cases()
