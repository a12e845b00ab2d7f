"""The CSV writer without pandas writes the bytes pandas' ``to_csv`` writes."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lapsim.io.csv_table import write_csv
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle
from lapsim.optimize.api import optimize_line
from lapsim.simulate.lap import simulate_lap


def pandas_bytes(tmp_path, columns, float_format="%.10g"):
    out = tmp_path / "pandas.csv"
    pd.DataFrame(columns).to_csv(out, index=False, float_format=float_format)
    return out.read_bytes()


def ours_bytes(tmp_path, columns, float_format="%.10g"):
    out = tmp_path / "ours.csv"
    write_csv(out, columns, float_format)
    return out.read_bytes()


def test_awkward_values_as_pandas_writes_them(tmp_path):
    rng = np.random.default_rng(0)
    floats = np.concatenate(
        [
            rng.normal(size=50) * 10.0 ** rng.integers(-20, 20, 50),
            [0.0, -0.0, np.nan, np.inf, -np.inf, 1e16, 123456789012.0, 5e-324, 0.1, 1 / 3],
        ]
    )
    n = len(floats)
    columns = {
        "x_m": floats,
        "f32": floats.astype(np.float32),
        "gear": rng.integers(-3, 9, n),
        "small": rng.integers(0, 3, n).astype(np.int8),
        "flag": rng.integers(0, 2, n).astype(bool),
        "limit": rng.choice(["power", "rev limit", 'say "hi"', "a,b", "", "line\nbreak"], n),
        "name, with comma": np.arange(n, dtype=float),
    }
    for fmt in ("%.10g", "%.6f"):
        assert ours_bytes(tmp_path, columns, fmt) == pandas_bytes(tmp_path, columns, fmt)


#: Text that csv must quote (delimiter, quote, line breaks) or not, and words as lapsim writes.
TEXT = st.one_of(
    st.sampled_from(["power", "braking", "rev limit", "", 'say "hi"', "a,b", "x\ny", "r\rs"]),
    st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=6),
)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(data=st.data(), n_rows=st.integers(0, 12), n_columns=st.integers(1, 5))
def test_any_table_is_written_as_pandas_writes_it(tmp_path_factory, data, n_rows, n_columns):
    """One or more columns of floats (NaN, infinities, subnormals), float32, integers, booleans
    and text that needs quoting or not: the fast writer's bytes are pandas' bytes."""
    tmp_path = tmp_path_factory.mktemp("csv")
    floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
    kinds = {
        "float": lambda: np.array(data.draw(st.lists(floats, min_size=n_rows, max_size=n_rows))),
        "float32": lambda: np.array(
            data.draw(st.lists(st.floats(width=32), min_size=n_rows, max_size=n_rows)),
            dtype=np.float32,
        ),
        "int": lambda: np.array(
            data.draw(st.lists(st.integers(-(2**62), 2**62), min_size=n_rows, max_size=n_rows)),
            dtype=np.int64,
        ),
        "bool": lambda: np.array(
            data.draw(st.lists(st.booleans(), min_size=n_rows, max_size=n_rows)), dtype=bool
        ),
        "text": lambda: data.draw(st.lists(TEXT, min_size=n_rows, max_size=n_rows)),
    }
    names = data.draw(
        st.lists(TEXT.filter(bool), min_size=n_columns, max_size=n_columns, unique=True)
    )
    columns = {name: kinds[data.draw(st.sampled_from(sorted(kinds)))]() for name in names}
    fmt = data.draw(st.sampled_from(["%.10g", "%.6f", "%.3e"]))
    assert ours_bytes(tmp_path, columns, fmt) == pandas_bytes(tmp_path, columns, fmt)


def test_lap_csv_is_the_dataframe_written_by_pandas(tmp_path):
    lap = simulate_lap(load_track("Monza"), load_vehicle("formula"))
    lap.to_csv(tmp_path / "lap.csv")
    lap.to_dataframe().to_csv(tmp_path / "pandas.csv", index=False, float_format="%.10g")
    assert (tmp_path / "lap.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()


def test_line_csv_is_the_dataframe_written_by_pandas(tmp_path):
    track = load_track("fsg")
    result = optimize_line(track, load_vehicle("fsae"), method="centerline")
    result.line_to_csv(tmp_path / "line.csv", track)
    result.line_dataframe(track).to_csv(tmp_path / "pandas.csv", index=False, float_format="%.10g")
    assert (tmp_path / "line.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()
    assert list(result.line_dataframe(track).columns) == ["distance_m", "x_m", "y_m", "lambda"]


def test_columns_of_unequal_length_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unequal length"):
        write_csv(tmp_path / "t.csv", {"a": [1.0, 2.0], "b": [1.0]})
