"""Hypothesis: random bytes, random numbers and random structures fed to every reader.

Each reader must either return a valid object or raise a :class:`~lapsim.errors.LapsimError`
whose message is one line; any other exception is a bug. Examples are derandomized (the same
on every machine and run) and the deadline is generous, so the tests do not depend on the
machine's speed; the size and count limits of the readers keep every example quick.
"""

from __future__ import annotations

import math
import tempfile
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lapsim.errors import LapsimError, terminal_safe
from lapsim.io import boundary_files, cones, line_files, track_catalog, track_files, vehicle_files
from lapsim.units import to_si

FUZZ = settings(
    max_examples=100,
    deadline=timedelta(seconds=10),
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
FEW = settings(FUZZ, max_examples=50)


def _outcome(call):
    """Call ``call()``; a LapsimError is fine (returned), anything else propagates."""
    try:
        return call()
    except LapsimError as exc:
        message = str(exc)
        assert message and "\n" not in message and "\x1b" not in message
        return exc


def _in_file(data: bytes, suffix: str, reader):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"fuzz{suffix}"
        path.write_bytes(data)
        return _outcome(lambda: reader(path))


READERS = {
    "centerline": (".csv", track_files.read_centerline_csv),
    "boundary": (".csv", boundary_files.read_boundary_points_csv),
    "fssim": (".yaml", cones.read_fssim_yaml),
    "eufs": (".csv", cones.read_eufs_csv),
    "epfl": (".csv", cones.read_epfl_cones_csv),
    "cone_map": (".csv", cones.read_cone_map),
    "line": (".csv", line_files.read_line),
    "vehicle": (".toml", vehicle_files.load_vehicle),
    "load_track": (".csv", track_catalog.load_track),
}

#: Byte strings that look a little like the real formats, so that the readers get past the
#: first line now and then.
_PREFIXES = [
    b"",
    b"x_m,y_m,w_tr_right_m,w_tr_left_m\n",
    b"x_left_m,y_left_m,x_right_m,y_right_m\n",
    b"tag,x,y\n",
    b"cone_type,X,Y\n",
    b"lambda\n",
    b"x_m,y_m\n",
    b"cones_left:\n",
    b"name = 'x'\n",
    b"\xef\xbb\xbf",
]


@pytest.mark.parametrize("reader", list(READERS))
@FUZZ
@given(prefix=st.sampled_from(_PREFIXES), body=st.binary(max_size=600))
def test_random_bytes(reader, prefix, body):
    suffix, read = READERS[reader]
    _in_file(prefix + body, suffix, read)


_CELLS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=-200, max_value=200).map(lambda x: f"{x:.3f}"),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.sampled_from(["", "nan", "inf", "-0", "1_000", "0x10", "1e400", " 5 ", "abc", "\x1b", "#"]),
)


def _table(header: str, rows: list[list[str]]) -> bytes:
    return (header + "\n" + "\n".join(",".join(r) for r in rows) + "\n").encode()


@FEW
@given(rows=st.lists(st.lists(_CELLS, min_size=3, max_size=5), max_size=12))
def test_random_centerline_numbers(rows):
    _in_file(
        _table("x_m,y_m,w_tr_right_m,w_tr_left_m", rows), ".csv", track_files.read_centerline_csv
    )


@FEW
@given(rows=st.lists(st.lists(_CELLS, min_size=4, max_size=4), max_size=12))
def test_random_boundary_numbers(rows):
    _in_file(
        _table("x_left_m,y_left_m,x_right_m,y_right_m", rows),
        ".csv",
        boundary_files.read_boundary_points_csv,
    )


@FEW
@given(
    rows=st.lists(
        st.tuples(
            st.sampled_from(["blue", "yellow", "orange", "big_orange", "car_start", "?"]),
            _CELLS,
            _CELLS,
        ),
        max_size=40,
    )
)
def test_random_cone_csv(rows):
    data = _table("tag,x,y,direction", [[t, x, y, "0"] for t, x, y in rows])
    result = _in_file(data, ".csv", cones.read_eufs_csv)
    if isinstance(result, cones.ConeMap):
        _outcome(lambda: cones.track_from_cones(result))


_NUMBERS = st.floats(min_value=-300, max_value=300, allow_nan=False)


@FEW
@given(
    left=st.lists(st.tuples(_NUMBERS, _NUMBERS), max_size=25),
    right=st.lists(st.tuples(_NUMBERS, _NUMBERS), max_size=25),
)
def test_random_cone_positions_build_a_track_or_refuse(left, right):
    cone_map = cones.ConeMap(
        np.array(left).reshape(-1, 2),
        np.array(right).reshape(-1, 2),
        np.zeros((0, 2)),
        np.zeros((0, 2)),
        None,
        None,
        "random",
    )
    track = _outcome(lambda: cones.track_from_cones(cone_map))
    assert isinstance(track, LapsimError) or len(track) >= 4


_YAML_LEAVES = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8))
_YAML = st.recursive(
    _YAML_LEAVES,
    lambda inner: st.one_of(
        st.lists(inner, max_size=6),
        st.dictionaries(
            st.sampled_from(
                [
                    "cones_left",
                    "cones_right",
                    "cones_orange",
                    "cones_orange_big",
                    "tk_device",
                    "starting_pose_front_wing",
                    "x",
                ]
            ),
            inner,
            max_size=4,
        ),
    ),
    max_leaves=40,
)


@FEW
@given(data=_YAML)
def test_random_yaml_structures(data):
    _in_file(yaml.safe_dump(data).encode(), ".yaml", cones.read_fssim_yaml)


@FUZZ
@given(
    rows=st.lists(st.tuples(_CELLS, _CELLS), max_size=10),
    header=st.sampled_from(["x_m,y_m", "lambda,x_m", "# x_m,y_m", "y_m,x_m"]),
)
def test_random_line_files(rows, header):
    _in_file(_table(header, [list(r) for r in rows]), ".csv", line_files.read_line)


_QUANTITY = st.one_of(
    st.floats(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.booleans(),
    st.none(),
    st.text(max_size=30),
    st.tuples(
        st.floats(allow_nan=True),
        st.sampled_from(
            ["kg", "rpm", "psi", "m", "lb-ft", "g0", "Hz", "%", "furlong", "kg**9", "", "1/s"]
        ),
    ).map(lambda t: f"{t[0]} {t[1]}"),
)


@settings(FUZZ, max_examples=200)
@given(value=_QUANTITY, unit=st.sampled_from(["kg", "m", "rad/s", "Pa", "N*m", "W", "1", "m/s^2"]))
def test_to_si_returns_a_finite_number_or_refuses(value, unit):
    result = _outcome(lambda: to_si(value, unit, where="fuzz"))
    assert isinstance(result, LapsimError) or math.isfinite(result)


_KEYS = st.sampled_from(
    [
        "mass",
        "name",
        "engine.rev_limit",
        "tire.pressure",
        "transmission.gear_ratios",
        "chassis.width",
        "aero.drag_area",
        "brakes.max_decel",
        "engine",
        "x.y",
        "description",
    ]
)


@settings(FUZZ, max_examples=80)
@given(key=_KEYS, value=st.one_of(st.text(max_size=40), _QUANTITY.map(str)))
def test_random_overrides(key, value):
    car = _outcome(lambda: vehicle_files.load_vehicle("fsae", [f"{key}={value}"]))
    if not isinstance(car, LapsimError):
        assert terminal_safe(car.name) == car.name  # nothing that could steer a terminal
