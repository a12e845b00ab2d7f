"""The command line's kept cars and tracks (lapsim.io.input_cache) read back as they were
built, and are built again whenever their file, options or lapsim's modules change."""

from __future__ import annotations

import dataclasses
import logging
import pickle
import subprocess
import sys

import numpy as np
import pytest

from lapsim.errors import ConfigError
from lapsim.io import input_cache
from lapsim.io.track_catalog import load_track
from lapsim.io.vehicle_files import load_vehicle, preset_names
from lapsim.simulate import lap as lap_module
from lapsim.simulate.lap import simulate_lap
from lapsim.track.path import Path
from lapsim.track.track import Track


def entries(folder, kind):
    return sorted(p.name for p in folder.glob(f"{kind}-*.pickle")) if folder.exists() else []


def same_value(a, b, where="") -> None:
    """``a`` and ``b`` hold the same values: arrays equal with the same dtype, shape, layout
    and write flag; records field by field."""
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), where
        assert a.flags.writeable == b.flags.writeable, where
        assert a.flags.c_contiguous == b.flags.c_contiguous, where
    elif isinstance(a, (Track, Path)):
        assert type(a) is type(b), where
        for field in dataclasses.fields(a):
            same_value(getattr(a, field.name), getattr(b, field.name), f"{where}.{field.name}")
    elif isinstance(a, tuple):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same_value(x, y, f"{where}[{i}]")
    else:
        assert type(a) is type(b) and a == b, where


@pytest.mark.parametrize("name", preset_names())
def test_a_kept_car_reads_back_as_it_was_validated(folder, name):
    overrides = ["tire.rolling_resistance=0.02"]
    built = input_cache.vehicle(name, overrides)
    assert len(entries(folder, "car")) == 1
    kept = input_cache.vehicle(name, overrides)
    assert kept is not built  # read back from the entry
    assert kept == built == load_vehicle(name, overrides)
    assert kept.model_dump() == load_vehicle(name, overrides).model_dump()


@pytest.mark.parametrize(("name", "step"), [("Monza", None), ("fsg", None), ("oval", 3.0)])
def test_a_kept_track_reads_back_as_it_was_built(folder, name, step):
    built = input_cache.track(name, step)
    kept = input_cache.track(name, step)
    assert kept is not built and len(entries(folder, "track")) == 1
    same_value(kept, load_track(name, step=step))


def test_the_step_and_the_file_are_the_key(folder, tmp_path):
    assert input_cache.track("oval", 2.0).step == 2.0
    assert input_cache.track("oval", 4.0).step == 4.0
    assert len(entries(folder, "track")) == 2
    car = tmp_path / "car.toml"
    text = load_vehicle_text("fsae")
    car.write_text(text)
    assert input_cache.vehicle(str(car)).mass == load_vehicle("fsae").mass
    car.write_text(edit_mass(text))
    assert input_cache.vehicle(str(car)).mass == 333.0  # the changed file, not the kept one
    assert len(entries(folder, "car")) == 2


def load_vehicle_text(name: str) -> str:
    from lapsim.io.vehicle_files import vehicle_source

    return vehicle_source(name)[0]


def edit_mass(text: str) -> str:
    lines = [("mass = 333.0" if line.startswith("mass =") else line) for line in text.splitlines()]
    assert "mass = 333.0" in lines
    return "\n".join(lines) + "\n"


def test_the_kept_packed_car_drives_the_same_lap(folder):
    import numba

    track = input_cache.track("oval")
    car = input_cache.vehicle("subaru-wrx-sti-2010")
    first = simulate_lap(track, car)
    input_cache.keep_packed(car)
    (entry,) = folder.glob("car-*.pickle")
    assert pickle.loads(entry.read_bytes())["packed"] is not None
    again = input_cache.vehicle("subaru-wrx-sti-2010")
    kept = lap_module.packed(again)  # remembered from the entry, not packed again
    fresh = lap_module.packed(load_vehicle("subaru-wrx-sti-2010"))
    assert numba.typeof(kept) == numba.typeof(fresh)
    same_value(kept, fresh)
    second = simulate_lap(track, again)
    assert second.lap_time == first.lap_time
    same_value(second.speed, first.speed)
    same_value(second.gear, first.gear)


def test_an_input_that_fails_is_not_kept(folder, tmp_path):
    bad = tmp_path / "car.toml"
    bad.write_text('name = "x"\nmass = "-3 kg"\n')
    with pytest.raises(ConfigError) as ours:
        input_cache.vehicle(str(bad))
    with pytest.raises(ConfigError) as theirs:
        load_vehicle(str(bad))
    assert str(ours.value) == str(theirs.value)
    with pytest.raises(ConfigError, match="unknown vehicle"):
        input_cache.vehicle("no-such-car")
    assert entries(folder, "car") == []


def test_a_car_whose_loading_warns_is_not_kept_and_warns_each_time(folder, tmp_path, caplog):
    car = tmp_path / "car.toml"
    car.write_text(grip_reference_off(load_vehicle_text("subaru-wrx-sti-2010")))
    for _ in range(2):
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            input_cache.vehicle(str(car))
        assert [r.getMessage()[:24] for r in caplog.records] == ["grip surface c[0][0] = 1"]
    assert entries(folder, "car") == []


def grip_reference_off(text: str) -> str:
    """The STI's file with its grip surface's factor at the reference 1.02 (loading it logs a
    warning)."""
    head, sep, tail = text.partition("coefficients = [[1.0")
    assert sep, "the STI's grip surface starts with [[1.0"
    return head + "coefficients = [[1.02" + tail


def test_a_warning_is_said_on_stderr_as_without_the_cache(tmp_path):
    """Without a handler of its own (the command line's case), the warning goes to stderr
    once per load, through logging's last resort, as it does from load_vehicle."""
    car = tmp_path / "car.toml"
    car.write_text(grip_reference_off(load_vehicle_text("subaru-wrx-sti-2010")))
    code = (
        "import sys\n"
        "from lapsim.io import input_cache, vehicle_files\n"
        f"input_cache._folder = lambda: __import__('pathlib').Path({str(tmp_path / 'k')!r})\n"
        f"vehicle_files.load_vehicle({str(car)!r})\n"
        "print('--', file=sys.stderr, flush=True)\n"
        f"input_cache.vehicle({str(car)!r}); input_cache.vehicle({str(car)!r})\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    plain, cached = res.stderr.split("--\n")
    assert plain.startswith("grip surface c[0][0] = 1.02")
    assert cached == plain * 2


def test_the_least_recently_used_entries_go_first(folder, monkeypatch):
    monkeypatch.setattr(input_cache, "MAX_ENTRIES", 2)
    for mass in (1000, 1100, 1200):
        input_cache.vehicle("subaru-wrx-sti-2010", [f"mass={mass}kg"])
    assert len(entries(folder, "car")) == 2
    assert input_cache.vehicle("subaru-wrx-sti-2010", ["mass=1200kg"]).mass == 1200.0
    before = set(entries(folder, "car"))
    input_cache.vehicle("subaru-wrx-sti-2010", ["mass=1000kg"])  # built again: 1100 goes
    after = set(entries(folder, "car"))
    assert len(after) == 2 and len(before & after) == 1


def test_an_entry_that_cannot_be_read_is_built_again(folder):
    input_cache.track("oval")
    (entry,) = folder.glob("track-*.pickle")
    entry.write_bytes(b"not a pickle")
    same_value(input_cache.track("oval"), load_track("oval"))
    assert pickle.loads(entry.read_bytes()) is not None  # written again


def test_arrays_read_back_as_they_were_and_views_are_not_kept():
    frozen = np.arange(6.0).reshape(2, 3)
    frozen.setflags(write=False)
    loaded = pickle.loads(input_cache._dumps((frozen, np.asfortranarray(np.ones((2, 3))))))
    assert not loaded[0].flags.writeable and np.array_equal(loaded[0], frozen)
    assert loaded[1].flags.writeable and loaded[1].flags.f_contiguous
    with pytest.raises(input_cache._NotKept):
        input_cache._dumps(np.arange(10.0)[::2])
