"""The readers' limits and strictness, each shown on a small hand-made file.

How quickly they refuse (the size check before reading, the YAML alias bomb, identical cones)
is measured by ``benchmarks/bench_inputs.py``, not asserted here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lapsim.errors import TrackError
from lapsim.io import boundary_files, cones, line_files, text, track_files
from lapsim.io.track_catalog import load_track

HEADER = "x_m,y_m,w_tr_right_m,w_tr_left_m"


def ring_rows(n: int = 40, radius: float = 60.0) -> list[str]:
    return [
        f"{radius * math.cos(2 * math.pi * i / n):.4f},"
        f"{radius * math.sin(2 * math.pi * i / n):.4f},4,4"
        for i in range(n)
    ]


def write(tmp_path, name: str, content: str | bytes):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


@pytest.mark.parametrize(
    "token, value",
    [
        ("12", 12.0),
        ("-0.5", -0.5),
        ("+.5e1", 5.0),
        ("1.", 1.0),
        ("1_000", None),
        ("nan", None),
        ("inf", None),
        ("0x10", None),
        ("1 2", None),
        ("", None),
        ("١٢", None),
    ],
)
def test_numbers_are_plain_decimals(token, value):
    assert text.parse_number(token) == value


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\x00\x01\x02", r"is binary, not text \(a NUL byte at line 1, byte 1\)"),
        (
            "x_m,y_m\ncaf\u00e9\n".encode("latin-1"),
            r"is not UTF-8 text: byte 0xe9 at line 2, byte 12",
        ),
        ("x_m,y_m\n".encode("utf-16"), r"is UTF-16 text; save it as UTF-8"),
    ],
)
def test_text_files_must_be_utf8(tmp_path, content, message):
    with pytest.raises(TrackError, match=rf"t.csv: the track file {message}"):
        track_files.read_text(write(tmp_path, "t.csv", content))


def test_size_is_checked_before_reading(tmp_path):
    path = tmp_path / "big.csv"
    with path.open("wb") as fh:
        fh.truncate(text.MAX_TABLE_BYTES + 1)
    with pytest.raises(
        TrackError,
        match=r"big.csv: the track file is 16.0 MB, larger than the "
        r"16.0 MB lapsim reads",
    ):
        track_files.read_text(path)


def test_a_folder_is_not_a_file(tmp_path):
    (tmp_path / "t.csv").mkdir()
    with pytest.raises(TrackError, match=r"t.csv: is a folder, expected a track file"):
        track_files.read_text(tmp_path / "t.csv")


@pytest.mark.parametrize(
    "row, message",
    [
        ("1_000,0,4,4", r"row 6: x_m must be a number, got '1_000' \(write it without '_'"),
        ("1,2,4,4,5", r"row 6: 5 values, but the first data row has 4"),
        ("1e300,0,4,4", r"row 6: x_m = 1e300 is out of range"),
        ("1,2,4,400", r"row 6: w_tr_left_m must be <= 100 m"),
    ],
)
def test_strict_rows(tmp_path, row, message):
    rows = ring_rows()
    rows[4] = row
    path = write(tmp_path, "c.csv", "\n".join([HEADER, *rows]))
    with pytest.raises(TrackError, match=rf"c.csv {message}"):
        track_files.read_centerline_csv(path)


def test_a_nan_first_row_is_data_not_a_header(tmp_path):
    path = write(tmp_path, "c.csv", "\n".join(["nan,0,4,4", *ring_rows()]))
    with pytest.raises(TrackError, match=r"c.csv row 1: x_m must be a finite number, got 'nan'"):
        track_files.read_centerline_csv(path)


def test_boundary_files_need_six_rows(tmp_path):
    rows = [
        f"{37 * math.cos(a):.3f},{37 * math.sin(a):.3f},{43 * math.cos(a):.3f},"
        f"{43 * math.sin(a):.3f}"
        for a in np.linspace(0, 2 * np.pi, 5, endpoint=False)
    ]
    path = write(tmp_path, "b.csv", "\n".join(["x_left_m,y_left_m,x_right_m,y_right_m", *rows]))
    with pytest.raises(TrackError, match=r"b.csv: need at least 6 data rows .*, got 5"):
        boundary_files.read_boundary_points_csv(path)


@pytest.mark.parametrize(
    "step, message",
    [
        (
            3000.0,
            r"a step of 3000 m is too large for this track \(377 m long; a track needs at "
            r"least 10 stations\): use at most 20 m",
        ),
        (
            30.0,
            r"a step of 30 m is too large for this track .*coarser stations cut its corners\): "
            r"use at most 20 m",
        ),
        (
            1e-4,
            r"a step of 0.0001 m gives 3.77e\+06 stations on this 377 m track, more than 500000",
        ),
        (float("nan"), r"step must be a finite number of metres > 0, got nan"),
        (0.0, r"step must be a finite number of metres > 0, got 0.0"),
    ],
)
def test_step_sanity(tmp_path, step, message):
    path = write(tmp_path, "c.csv", "\n".join([HEADER, *ring_rows()]))
    with pytest.raises(TrackError, match=rf"c.csv: {message}"):
        track_files.read_centerline_csv(path, step=step)


def test_a_continent_sized_track_is_refused(tmp_path):
    path = write(tmp_path, "c.csv", f"{HEADER}\n0,0,4,4\n9e6,0,4,4\n9e6,9e6,4,4\n0,9e6,4,4\n")
    with pytest.raises(
        TrackError,
        match=r"c.csv: the track is 3.6e\+07 m long, more than the "
        r"100 km lapsim accepts",
    ):
        track_files.read_centerline_csv(path)


def test_geometry_errors_name_the_file(tmp_path):
    with pytest.raises(TrackError, match=r"^c.csv"):
        track_files.track_from_centerline(
            [0, 1e-9, 2e-9, 3e-9],
            [0, 0, 0, 0],
            [1] * 4,
            [1] * 4,
            closed=False,
            step=0.5,
            name="c",
            label="c.csv",
        )


# --- cone maps ---------------------------------------------------------------------------------


def test_yaml_aliases_are_refused_before_they_expand(tmp_path):
    pairs = zip("abcdefgh", "bcdefghi", strict=True)
    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in pairs
    )
    with pytest.raises(TrackError, match=r"bomb.yaml line 1: YAML anchors and aliases"):
        cones.read_fssim_yaml(write(tmp_path, "bomb.yaml", bomb))


def test_yaml_nesting_is_capped(tmp_path):
    deep = "".join("  " * i + f"k{i}:\n" for i in range(12)) + "  " * 12 + "v: 1\n"
    with pytest.raises(TrackError, match=r"deep.yaml line 9: YAML nesting deeper than 8 levels"):
        cones.read_fssim_yaml(write(tmp_path, "deep.yaml", deep))


def test_identical_cones_are_merged_fast(tmp_path):
    rows = ["blue,1.0,2.0"] * 5000 + ["yellow,3.0,4.0"] * 5000
    path = write(tmp_path, "same.csv", "tag,x,y\n" + "\n".join(rows))
    with pytest.raises(
        TrackError,
        match=r"same.csv: need at least 3 distinct blue \(left\) "
        r"cones, got 1",
    ):
        cones.read_cone_track(path)


def test_too_many_cones_are_refused_by_the_row_count(tmp_path):
    path = write(tmp_path, "many.csv", "tag,x,y\n" + "blue,1.0,2.0\n" * 20_000)
    with pytest.raises(TrackError, match=r"many.csv: 20002 lines, more than the 10100 rows"):
        cones.read_eufs_csv(path)


def test_stacked_cones_are_a_broken_map():
    ring = [[18 * math.cos(a), 18 * math.sin(a)] for a in np.linspace(0, 6.28, 30)]
    stacked = np.array(ring + [[5 + i * 1e-4, 5.0] for i in range(20)])
    with pytest.raises(
        TrackError,
        match=r"m.yaml: more than 8 blue cones within 0.01 m of "
        r"\(5.00, 5.00\)",
    ):
        cones._unique(stacked, label="m.yaml", side="blue")


def test_near_duplicates_keep_the_first():
    pts = np.array([[0.0, 0.0], [5.0, 0.0], [0.004, 0.0], [5.0, 0.0], [9.0, 1.0]])
    assert cones._unique(pts).tolist() == [[0.0, 0.0], [5.0, 0.0], [9.0, 1.0]]


# --- line files ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "content, message",
    [
        ("x_m,y_m\n0,0\n1,0\n", r"a line needs at least 4 points \(rows\), got 2"),
        ("x_m,y_m\n0,0\n1,0\n1,0\n2,0\n", r"lines 3 and 4: the same point \(1, 0\) twice in a row"),
        ("x_m,y_m\n0,0\n1,nan\n", r"line 3: y_m must be a finite number, got 'nan'"),
        ("lambda\n0.5\n-0.1\n", r"line 3: lambda must be in \[0, 1\]"),
        ("a,b\n1,2\n", r"line 1: a line file needs a 'lambda' column or 'x_m' and 'y_m' columns"),
        ("x_m,y_m\n0,0,9\n", r"line 2: 3 values, but the header names 2 columns"),
    ],
)
def test_line_files(tmp_path, content, message):
    path = write(tmp_path, "l.csv", content)
    with pytest.raises(TrackError, match=rf"l.csv.*{message}"):
        line_files.read_line(path)


def test_a_line_file_reads_lambda_and_points(tmp_path):
    path = write(tmp_path, "l.csv", "# x_m,y_m,lambda\n0,0,0.5\n1,0,0.5\n2,0,0.4\n3,1,0.4\n")
    data = line_files.read_line(path)
    assert data["x"].tolist() == [0, 1, 2, 3] and data["lambda"].tolist() == [0.5, 0.5, 0.4, 0.4]


def test_a_missing_track_file_is_named(tmp_path):
    with pytest.raises(TrackError, match=r"nope.csv: track file not found"):
        load_track(tmp_path / "nope.csv")
