"""What ``lapsim tracks``, ``lapsim cars`` and ``lapsim cars --show NAME`` print about the
bundled data, kept in a file so that they print it at once.

Listing the tracks builds every one of them (about 2 s, SciPy included), and listing the cars
or showing one validates the car files (NumPy and pydantic, about half a second), yet the
answers change only with lapsim's modules or its data. So the first listing computes them
(:func:`lapsim.io.track_catalog.list_tracks`, :func:`lapsim.io.vehicle_files.list_vehicles`,
:func:`~lapsim.io.vehicle_files.dump_vehicle_toml`) and keeps them with the key they were
computed under: lapsim's version and the size and modification time of every module and data
file of the package. A listing whose key no longer matches, or that cannot be read, is
computed again; ``lapsim warmup`` computes both (:func:`build`). They are kept where lapsim
keeps its compiled code (:func:`lapsim._paths.cache_file`); where nothing can be written they
are computed every time.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from typing import Any

from lapsim import __version__
from lapsim._paths import cache_file, module_stamps

#: The listings: name -> what computes it.
_BUILDERS: dict[str, Callable[[], dict[str, Any]]] = {}


def _key() -> str:
    parts = [__version__, *module_stamps(data=True)]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _cached(name: str, key: str | None = None) -> dict[str, Any]:
    """The listing ``name``, from its file if that holds the current key, else computed (and
    kept, if it can be)."""
    key = key or _key()
    path = cache_file(f"listing-{name}")
    if path is not None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            data = None
        if isinstance(data, dict) and data.get("key") == key:
            return data["value"]
    value = _BUILDERS[name]()
    if path is not None:
        from lapsim.io.atomic import atomic_path

        try:
            with atomic_path(path) as tmp:
                tmp.write_text(json.dumps({"key": key, "value": value}), encoding="utf-8")
        except OSError:  # a cache that cannot be written: computed again next time
            pass
    return value


def _tracks() -> dict[str, Any]:
    from dataclasses import asdict

    from lapsim.io.track_catalog import list_tracks

    return {"tracks": [asdict(info) for info in list_tracks()]}


def _cars() -> dict[str, Any]:
    from dataclasses import asdict

    from lapsim.io.vehicle_files import dump_vehicle_toml, list_vehicles, load_vehicle

    infos = list_vehicles()
    return {
        "cars": [asdict(info) for info in infos],
        "files": {info.name: dump_vehicle_toml(load_vehicle(info.name)) for info in infos},
    }


_BUILDERS.update(tracks=_tracks, cars=_cars)


def tracks() -> list[dict[str, Any]]:
    """The fields of each :class:`~lapsim.io.track_catalog.TrackInfo` of the bundled tracks."""
    return _cached("tracks")["tracks"]


def cars() -> list[dict[str, Any]]:
    """The fields of each :class:`~lapsim.io.vehicle_files.VehicleInfo` of the bundled cars."""
    return _cached("cars")["cars"]


def car_file(name: str) -> str | None:
    """The full resolved file of the bundled car ``name`` (found as ``load_vehicle`` finds a
    preset), or None if ``name`` is not one."""
    from lapsim.io.vehicle_files import preset_name

    preset = preset_name(name)
    return None if preset is None else _cached("cars")["files"].get(preset)


def build() -> None:
    """Compute every listing that is not kept under the current key."""
    key = _key()
    for name in _BUILDERS:
        _cached(name, key)
