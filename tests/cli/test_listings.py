"""The kept listings of ``lapsim tracks`` and ``lapsim cars``: what the catalogues compute,
computed again whenever a module or a data file changes, never trusted when damaged."""

from __future__ import annotations

from dataclasses import asdict

import pytest

from lapsim.cli import listings
from lapsim.io.track_catalog import list_tracks
from lapsim.io.vehicle_files import dump_vehicle_toml, list_vehicles, load_vehicle


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """lapsim's cache folder in tmp_path (where the listings are kept)."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    return tmp_path


@pytest.fixture
def counted(cache, monkeypatch):
    """The listings computed by a stand-in that counts its calls."""
    calls: list[str] = []

    def builder(name: str):
        def build():
            calls.append(name)
            return {"tracks": [{"name": f"{name}-{len(calls)}"}]}

        return build

    monkeypatch.setattr(listings, "_BUILDERS", {"tracks": builder("tracks")})
    return calls


def test_the_kept_listings_are_what_the_catalogues_compute(cache, monkeypatch):
    assert listings.tracks() == [asdict(info) for info in list_tracks()]
    assert listings.cars() == [asdict(info) for info in list_vehicles()]
    assert listings.car_file(" FSAE ") == dump_vehicle_toml(load_vehicle("fsae"))
    assert listings.car_file("fsae.toml") is None and listings.car_file("nope") is None
    kept = {p.name.split("-")[2] for p in cache.glob("lapsim-listing-*.json")}
    assert kept == {"cars", "tracks"}

    def fail():
        raise AssertionError("computed again")

    monkeypatch.setattr(listings, "_BUILDERS", {"tracks": fail, "cars": fail})
    assert listings.tracks() == [asdict(info) for info in list_tracks()]  # read back, exact
    assert listings.car_file("fsae") == dump_vehicle_toml(load_vehicle("fsae"))


def test_a_changed_module_or_data_file_computes_it_again(counted, monkeypatch):
    first = listings.tracks()
    assert listings.tracks() == first and counted == ["tracks"]
    stamps = listings.module_stamps

    def changed(*args, **kwargs):
        return [*stamps(*args, **kwargs), "data/tracks/oval/oval.csv:1:2"]

    monkeypatch.setattr(listings, "module_stamps", changed)
    assert listings.tracks() != first and counted == ["tracks", "tracks"]


def test_a_damaged_file_is_computed_again(counted, cache):
    listings.tracks()
    (kept,) = cache.glob("lapsim-listing-tracks-*.json")
    for damage in ("", "{not json", "[1, 2]", '{"key": 3}'):
        kept.write_text(damage)
        assert listings.tracks()[0]["name"].startswith("tracks-")
    assert len(counted) == 5


def test_nowhere_to_keep_it_computes_it_every_time(counted, monkeypatch):
    monkeypatch.setattr(listings, "cache_file", lambda name: None)
    listings.tracks()
    listings.tracks()
    assert counted == ["tracks", "tracks"]
