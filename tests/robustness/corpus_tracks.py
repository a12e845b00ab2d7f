"""Corpus cases: track files (centerline CSV, boundary-points CSV) and cone maps (FSSIM YAML,
EUFS CSV, EPFL CSV), each spoilt in one way. See :mod:`tests.robustness.corpus`."""

from __future__ import annotations

import math

from tests.robustness.corpus import BASE, case, folder, garbage, raw, sparse, text

CL_HEADER = "# x_m,y_m,w_tr_right_m,w_tr_left_m"
BD_HEADER = "x_left_m,y_left_m,x_right_m,y_right_m"


def circle_rows(n: int = 40, radius: float = 60.0, width: float = 4.0) -> list[str]:
    """A valid closed centerline: a circle driven counter-clockwise."""
    rows = []
    for i in range(n):
        t = 2 * math.pi * i / n
        rows.append(f"{radius * math.cos(t):.4f},{radius * math.sin(t):.4f},{width},{width}")
    return rows


def gate_rows(n: int = 12, radius: float = 40.0, half: float = 3.0) -> list[str]:
    """Valid boundary points: gates of a circle (left = inside, counter-clockwise)."""
    rows = []
    for i in range(n):
        t = 2 * math.pi * i / n
        c, s = math.cos(t), math.sin(t)
        rows.append(
            f"{(radius - half) * c:.4f},{(radius - half) * s:.4f},"
            f"{(radius + half) * c:.4f},{(radius + half) * s:.4f}"
        )
    return rows


def _track(id: str, name: str, content, expect=(), **kw):
    """A case running ``simulate`` on the track file ``tracks/<name>``."""
    writer = content if callable(content) else text(content)
    args = ["simulate", "--track", f"{{dir}}/tracks/{name}", "--car", "fsae", "--no-plots"]
    return case(id, args, (name, *expect), [(f"tracks/{name}", writer)], **kw)


def _with_row(rows: list[str], index: int, row: str, header: str = CL_HEADER) -> str:
    rows = list(rows)
    rows[index] = row
    return "\n".join([header, *rows]) + "\n"


def centerline_cases() -> list:
    good = circle_rows()
    row6 = "row 6"  # rows[4] is on line 6 (the header is line 1)
    c = [
        _track("centerline-empty-file", "empty.csv", "", ["no data rows"]),
        _track("centerline-header-only", "header_only.csv", CL_HEADER + "\n", ["no data rows"]),
        _track(
            "centerline-binary-garbage", "garbage.csv", raw(garbage(4000, 7) + b"\0"), ["binary"]
        ),
        _track(
            "centerline-random-bytes-no-nul",
            "noise.csv",
            raw(bytes(b for b in garbage(3000, 11) if b)),
            ["UTF-8"],
        ),
        _track(
            "centerline-latin1",
            "latin1.csv",
            text("# x_m,y_m,w_tr_right_m,w_tr_left_m  café\n" + "\n".join(good), "latin-1"),
            ["not UTF-8", "line 1"],
        ),
        _track(
            "centerline-utf16",
            "utf16.csv",
            text(CL_HEADER + "\n" + "\n".join(good), "utf-16"),
            ["UTF-16"],
        ),
        _track(
            "centerline-bom-two-rows",
            "bom.csv",
            text("\ufeff" + CL_HEADER + "\n0,0,1,1\n10,0,1,1\n"),
            ["at least 4"],
        ),
        _track(
            "centerline-two-rows",
            "two.csv",
            f"{CL_HEADER}\n0,0,2,2\n10,0,2,2\n",
            ["at least 4", "got 2"],
        ),
        _track(
            "centerline-three-rows",
            "three.csv",
            "\n".join([CL_HEADER, *good[:3]]) + "\n",
            ["at least 4", "got 3"],
        ),
        _track(
            "centerline-nan-x", "nan.csv", _with_row(good, 4, "nan,0,4,4"), [row6, "x_m", "finite"]
        ),
        _track("centerline-inf-y", "inf.csv", _with_row(good, 4, "1,inf,4,4"), [row6, "y_m"]),
        _track(
            "centerline-digit-separator",
            "underscore.csv",
            _with_row(good, 4, "1_000,0,4,4"),
            [row6, "x_m", "'_'"],
        ),
        _track("centerline-hex-number", "hex.csv", _with_row(good, 4, "0x10,0,4,4"), [row6, "x_m"]),
        _track("centerline-word", "word.csv", _with_row(good, 4, "abc,0,4,4"), [row6, "'abc'"]),
        _track(
            "centerline-empty-cell",
            "cell.csv",
            _with_row(good, 4, "1,,4,4"),
            [row6, "y_m is missing"],
        ),
        _track(
            "centerline-three-columns",
            "cols3.csv",
            _with_row(good, 4, "1,2,4"),
            [row6, "expected 4 values"],
        ),
        _track(
            "centerline-five-columns",
            "cols5.csv",
            _with_row(good, 4, "1,2,4,4,9"),
            [row6, "5 values"],
        ),
        _track(
            "centerline-semicolons",
            "semi.csv",
            "x_m;y_m;w_tr_right_m;w_tr_left_m\n" + "\n".join(r.replace(",", ";") for r in good),
            ["row 2", "x_m"],
        ),
        _track(
            "centerline-unit-in-cell",
            "units.csv",
            _with_row(good, 4, "1,2,4 m,4"),
            [row6, "w_tr_right_m"],
        ),
        _track(
            "centerline-negative-width",
            "negw.csv",
            _with_row(good, 4, "1,2,4,-1.5"),
            [row6, "w_tr_left_m", "> 0"],
        ),
        _track(
            "centerline-zero-width",
            "zerow.csv",
            _with_row(good, 4, "1,2,0,4"),
            [row6, "w_tr_right_m", "> 0"],
        ),
        _track(
            "centerline-huge-width",
            "hugew.csv",
            _with_row(good, 4, "1,2,4,1e6"),
            [row6, "w_tr_left_m", "<= 100"],
        ),
        _track(
            "centerline-huge-coordinate",
            "hugex.csv",
            _with_row(good, 4, "1e300,2,4,4"),
            [row6, "x_m", "out of range"],
        ),
        _track(
            "centerline-continent-sized",
            "continent.csv",
            f"{CL_HEADER}\n0,0,4,4\n9e6,0,4,4\n9e6,9e6,4,4\n0,9e6,4,4\n",
            ["long", "metres"],
        ),
        _track(
            "centerline-all-points-equal",
            "same.csv",
            "\n".join([CL_HEADER, *["5,5,3,3"] * 8]) + "\n",
            ["rows 2 and 3", "repeated"],
        ),
        _track(
            "centerline-repeated-point",
            "repeat.csv",
            _with_row(good, 5, good[4]),
            ["rows 6 and 7", "repeated"],
        ),
        _track(
            "centerline-back-and-forth",
            "zigzag.csv",
            "\n".join([CL_HEADER, "0,0,2,2", "50,0,2,2", "0,0.5,2,2", "50,0.5,2,2", "0,1,2,2"])
            + "\n",
            [],
        ),
        _track(
            "centerline-widths-too-wide-for-bend",
            "tight.csv",
            "\n".join([CL_HEADER, *circle_rows(40, 5.0, 8.0)]) + "\n",
            ["fold"],
        ),
        _track(
            "centerline-too-many-rows",
            "manyrows.csv",
            text(CL_HEADER + "\n" + "0,0,1,1\n" * 200_001),
            ["more than the 200000 rows"],
        ),
        _track("centerline-oversized-file", "huge.csv", sparse(16 * 2**20 + 1), ["larger than"]),
        _track("centerline-one-long-line", "longline.csv", "1," * 300_000 + "1\n", ["at least 4"]),
        _track(
            "centerline-second-header",
            "twohead.csv",
            "\n".join([CL_HEADER, *good[:5], "x_m,y_m,w_tr_right_m,w_tr_left_m", *good[5:]]),
            ["row 7", "'x_m'"],
        ),
        _track(
            "centerline-escape-in-cell",
            "esc.csv",
            _with_row(good, 4, "\x1b[31m1,2,4,4"),
            [row6, "x_m", "\\x1b"],
        ),
        _track("centerline-newline-in-file-name", "new\nline.csv", "", ["new\\nline.csv"]),
        _track("centerline-escape-in-file-name", "red\x1b[31m.csv", "", ["red\\x1b[31m.csv"]),
        _track(
            "centerline-crlf-bad-value",
            "crlf.csv",
            _with_row(good, 4, "1,2,x,4").replace("\n", "\r\n"),
            [row6, "w_tr_right_m"],
        ),
        _track(
            "centerline-nul-in-middle",
            "nul.csv",
            raw(("\n".join([CL_HEADER, *good[:10]]) + "\n").encode() + b"1,\x002,3,4\n"),
            ["binary", "line 12"],
        ),
        _track("centerline-folder-not-file", "folder.csv", folder("a.txt"), ["is a folder"]),
        _track(
            "centerline-nan-first-row",
            "nanfirst.csv",
            "nan,0,1,1\n" + "\n".join(good),
            ["row 1", "finite"],
        ),
    ]
    c.append(
        case(
            "centerline-missing-file",
            [*BASE[:2], "{dir}/tracks/missing.csv", *BASE[3:]],
            ["missing.csv", "not found"],
        )
    )
    c.append(
        case(
            "centerline-unknown-bundled-name",
            ["simulate", "--track", "Monzza", "--car", "fsae"],
            ["Monzza", "unknown track"],
        )
    )
    c.append(
        case(
            "centerline-empty-track-argument",
            ["simulate", "--track", "", "--car", "fsae"],
            ["is a folder"],
        )
    )
    return c


def boundary_cases() -> list:
    good = gate_rows()

    def rows(items: list[str]) -> str:
        return "\n".join([BD_HEADER, *items]) + "\n"

    swapped = [",".join(r.split(",")[2:] + r.split(",")[:2]) for r in good]
    return [
        _track("boundary-five-rows", "five.csv", rows(good[:5]), ["at least 6", "got 5"]),
        _track(
            "boundary-five-gates-and-closing-repeat",
            "fiverep.csv",
            rows(gate_rows(5) + gate_rows(5)[:1]),
            ["at least 6"],
        ),
        _track(
            "boundary-left-right-swapped",
            "swapped.csv",
            rows(swapped),
            ["row 2", "left point lies right"],
        ),
        _track(
            "boundary-left-equals-right",
            "coincide.csv",
            rows(good[:4] + ["1,1,1,1"] + good[5:]),
            ["row 6", "coincide"],
        ),
        _track(
            "boundary-nan",
            "bnan.csv",
            rows(good[:4] + ["nan,1,2,3"] + good[5:]),
            ["row 6", "x_left_m"],
        ),
        _track(
            "boundary-digit-separator",
            "bsep.csv",
            rows(good[:4] + ["1_0,1,2,3"] + good[5:]),
            ["row 6", "x_left_m", "'_'"],
        ),
        _track(
            "boundary-missing-column",
            "bcol.csv",
            rows(good[:4] + ["1,2,3"] + good[5:]),
            ["row 6", "expected 4 values"],
        ),
        _track(
            "boundary-repeated-gate",
            "brep.csv",
            rows(good[:5] + [good[4]] + good[5:]),
            ["rows 6 and 7", "repeated"],
        ),
        _track(
            "boundary-huge-coordinate",
            "bhuge.csv",
            rows(good[:4] + ["1e200,0,1,1"] + good[5:]),
            ["row 6", "out of range"],
        ),
        _track("boundary-binary", "bbin.csv", raw(b"x_left_m\0" + garbage(500, 3)), ["binary"]),
        _track("boundary-all-rows-equal", "bsame.csv", rows([good[0]] * 8), ["repeated"]),
    ]


# --- cone maps -------------------------------------------------------------------------------


def _fssim(left, right, extra: str = "") -> str:
    def block(name, cones):
        if not cones:
            return f"{name}: []\n"
        return f"{name}:\n" + "".join(f"- [{x}, {y}]\n" for x, y in cones)

    return block("cones_left", left) + block("cones_right", right) + extra


def _ring(n: int, radius: float) -> list[tuple[float, float]]:
    return [
        (
            round(radius * math.cos(2 * math.pi * i / n), 3),
            round(radius * math.sin(2 * math.pi * i / n), 3),
        )
        for i in range(n)
    ]


def fssim_cases() -> list:
    left, right = _ring(30, 18.0), _ring(36, 22.0)
    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
        f"*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, "
        f"*{chr(97 + i)}]\n"
        for i in range(8)
    )
    return [
        _track("fssim-alias-bomb", "bomb.yaml", bomb, ["aliases", "line 1"]),
        _track(
            "fssim-simple-alias",
            "alias.yaml",
            "cones_left: &c\n- [0, 0]\n- [1, 0]\n- [2, 0]\ncones_right: *c\n",
            ["aliases"],
        ),
        _track(
            "fssim-deep-list-nesting",
            "deep.yaml",
            "cones_left: " + "[" * 5000 + "]" * 5000,
            ["nesting", "line 1"],
        ),
        _track(
            "fssim-deep-map-nesting",
            "deepmap.yaml",
            "".join("  " * i + f"k{i}:\n" for i in range(60)) + "  " * 60 + "v: 1\n",
            ["nesting"],
        ),
        _track(
            "fssim-invalid-yaml",
            "invalid.yaml",
            "cones_left: [1, 2\ncones_right: ]]\n",
            ["not valid YAML"],
        ),
        _track("fssim-empty", "empty.yaml", "", ["cones_left and cones_right"]),
        _track(
            "fssim-missing-right",
            "noright.yaml",
            _fssim(left, [])[: -len("cones_right: []\n")],
            ["cones_right"],
        ),
        _track(
            "fssim-strings-as-cones",
            "strings.yaml",
            "cones_left: [a, b, c]\ncones_right: [d, e, f]\n",
            ["cones_left", "[x, y]"],
        ),
        _track(
            "fssim-nan-cone",
            "nan.yaml",
            _fssim(left[:5] + [(".nan", 1)] + left[5:], right),
            ["cones_left[5]", "finite"],
        ),
        _track(
            "fssim-huge-integer",
            "bigint.yaml",
            _fssim(left + [(10**400, 1)], right),
            ["cones_left"],
        ),
        _track(
            "fssim-huge-float",
            "bigfloat.yaml",
            _fssim(left + [(1e200, 1)], right),
            ["cones_left[30]", "out of range"],
        ),
        _track(
            "fssim-two-blue-cones", "twoblue.yaml", _fssim(left[:2], right), ["at least 3 blue"]
        ),
        _track(
            "fssim-20000-cones", "many.yaml", _fssim([(1.0, 2.0)] * 20_000, right), ["more than"]
        ),
        _track("fssim-oversized", "huge.yaml", sparse(2 * 2**20), ["larger than"]),
        _track("fssim-binary", "bin.yaml", raw(garbage(2000, 5) + b"\0"), ["binary"]),
        _track(
            "fssim-python-tag",
            "tag.yaml",
            "cones_left: !!python/object/apply:os.system [echo hi]\ncones_right: []\n",
            ["not valid YAML"],
        ),
        _track(
            "fssim-bad-start-pose",
            "pose.yaml",
            _fssim(left, right, "starting_pose_front_wing: [1, 2]\n"),
            ["starting_pose_front_wing"],
        ),
        _track(
            "fssim-bad-timing",
            "timing.yaml",
            _fssim(left, right, "tk_device: [[a, b], [c, d]]\n"),
            ["tk_device"],
        ),
        _track(
            "fssim-blue-on-the-right",
            "swap.yaml",
            _fssim(right, left, "starting_pose_front_wing: [20, 0, 1.5708]\n"),
            ["blue must be left"],
        ),
        _track(
            "fssim-scattered-cones",
            "scatter.yaml",
            _fssim(
                [(0, 0), (100, 0), (0, 100), (100, 100), (50, 300)],
                [(5, 5), (105, 5), (5, 105), (105, 105)],
            ),
        ),
        _track(
            "fssim-latin1",
            "latin1.yaml",
            text("# café\n" + _fssim(left, right), "latin-1"),
            ["not UTF-8"],
        ),
        _track(
            "fssim-stacked-cones",
            "stacked.yaml",
            _fssim(left + [(5 + i * 1e-4, 5) for i in range(30)], right),
            ["within 0.01 m"],
        ),
    ]


def _eufs(rows: list[str]) -> str:
    return "tag,x,y,direction,x_variance,y_variance,xy_covariance\n" + "\n".join(rows) + "\n"


def _eufs_ring() -> list[str]:
    return [f"blue,{x},{y},0,0,0,0" for x, y in _ring(30, 18.0)] + [
        f"yellow,{x},{y},0,0,0,0" for x, y in _ring(36, 22.0)
    ]


def cone_csv_cases() -> list:
    good = _eufs_ring()
    epfl_head = "cone_type,X,Y,Z,std_X,std_Y,std_Z,right,left\n"
    epfl_good = [r.replace(",0,0,0,0", ",0,0,0,0,0,0") for r in good]

    def epfl(rows):
        return epfl_head + "\n".join(rows) + "\n"

    return [
        _track(
            "eufs-20000-identical-cones",
            "identical.csv",
            _eufs(["blue,1.0,2.0,0,0,0,0"] * 20_000),
            ["more than"],
        ),
        _track(
            "eufs-5000-identical-cones-each-side",
            "identical5k.csv",
            _eufs(["blue,1.0,2.0,0,0,0,0"] * 5000 + ["yellow,3.0,4.0,0,0,0,0"] * 5000),
            ["at least 3 distinct blue"],
        ),
        _track(
            "eufs-stacked-near-duplicates",
            "stacked.csv",
            _eufs(good + [f"blue,{5 + i * 1e-4},5,0,0,0,0" for i in range(40)]),
            ["within 0.01 m"],
        ),
        _track("eufs-header-only", "ehead.csv", _eufs([]), ["at least 3 blue"]),
        _track("eufs-missing-x-column", "nox.csv", "tag,y\nblue,1\n", ["expected the columns"]),
        _track(
            "eufs-nan-x",
            "enan.csv",
            _eufs(good[:3] + ["blue,nan,1,0,0,0,0"] + good[3:]),
            ["row 5", "x"],
        ),
        _track(
            "eufs-digit-separator",
            "esep.csv",
            _eufs(good[:3] + ["blue,1_0,1,0,0,0,0"] + good[3:]),
            ["row 5", "'_'"],
        ),
        _track(
            "eufs-empty-y",
            "ey.csv",
            _eufs(good[:3] + ["blue,1,,0,0,0,0"] + good[3:]),
            ["row 5", "y is missing"],
        ),
        _track(
            "eufs-bad-direction",
            "edir.csv",
            _eufs(good + ["car_start,0,0,north,0,0,0"]),
            ["direction"],
        ),
        _track(
            "eufs-huge-field",
            "field.csv",
            _eufs(good[:3] + ['blue,"' + "9" * 200_000 + '",1,0,0,0,0']),
            ["not a valid CSV row"],
        ),
        _track("eufs-binary", "ebin.csv", raw(b"tag,x,y\n" + garbage(800, 9) + b"\0"), ["binary"]),
        _track("eufs-only-blue", "eblue.csv", _eufs(good[:30]), ["3 yellow"]),
        _track(
            "eufs-escape-tag",
            "eesc.csv",
            _eufs([r.replace("blue", "\x1b[2Jblue") for r in good]),
            ["at least 3 blue"],
        ),
        _track(
            "eufs-huge-coordinate",
            "ehuge.csv",
            _eufs(good[:3] + ["blue,1e300,1,0,0,0,0"] + good[3:]),
            ["row 5", "out of range"],
        ),
        _track("epfl-missing-X", "noX.csv", "cone_type,Y\nblue,1\n", ["expected the columns"]),
        _track(
            "epfl-nan",
            "pnan.csv",
            epfl(epfl_good[:2] + ["blue,1,nan,0,0,0,0,0,1"] + epfl_good[2:]),
            ["row 4", "Y"],
        ),
        _track(
            "epfl-huge-value",
            "phuge.csv",
            epfl(epfl_good[:2] + ["blue,1e99,1,0,0,0,0,0,1"] + epfl_good[2:]),
            ["row 4", "out of range"],
        ),
        _track(
            "epfl-two-yellow", "pyellow.csv", epfl(epfl_good[:30] + epfl_good[30:32]), ["2 yellow"]
        ),
    ]


def cases() -> list:
    return centerline_cases() + boundary_cases() + fssim_cases() + cone_csv_cases()
