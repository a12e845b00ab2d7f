"""The bundled tracks, and ``load_track`` for a bundled name or a file path (beside
``load_vehicle`` in :mod:`lapsim.io.vehicle_files`).

>>> track = load_track("Monza", step=1.0)
>>> [info.name for info in list_tracks()][:3]
['Austin', 'Budapest', 'Catalunya']

Data sets, origins and licenses: ``lapsim/data/tracks/ATTRIBUTION.md``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path as FilePath
from typing import TYPE_CHECKING

from lapsim.errors import TrackError

if TYPE_CHECKING:  # the readers import NumPy: the catalogue itself is quick to import
    from lapsim.track.track import Track

_RACETRACK = "TUMFTM/racetrack-database @ e59595d (2021-09-18), tracks/{}.csv; LGPL-3.0"
_GRTO = (
    "TUMFTM/global_racetrajectory_optimization @ a9995e2 (2021-04-01), "
    "inputs/tracks/{}.csv; LGPL-3.0"
)
_AMZ = "AMZ-Racing/fssim @ cf652d8 (2019-07-07), tracks_yaml/{}.yaml; MIT, (c) 2019 AMZ"
_EPFL = (
    "EPFL-RT-Driverless/track_database @ 1ab71dc (2025-08-09), data/{}; MIT, (c) 2022 "
    "Tudor Oancea, EPFL Racing Team Driverless"
)
_EUFS = (
    "QUT-Motorsport/eufs_sim @ 7e60315 (2025-01-24), eufs_tracks/csv/{}.csv; MIT, (c) 2020 "
    "Edinburgh University Formula Student"
)

_CIRCUITS = (
    "Austin",
    "Budapest",
    "Catalunya",
    "Hockenheim",
    "IMS",
    "Melbourne",
    "MexicoCity",
    "Montreal",
    "Monza",
    "MoscowRaceway",
    "Norisring",
    "Nuerburgring",
    "Oschersleben",
    "Sakhir",
    "SaoPaulo",
    "Sepang",
    "Shanghai",
    "Silverstone",
    "Sochi",
    "Spielberg",
)


@dataclass(frozen=True, slots=True)
class _Entry:
    name: str
    path: str  # relative to lapsim/data/tracks
    reader: str  # "centerline", "boundary" or "cones"
    kind: str
    closed: bool | None
    source: str


def _entries() -> list[_Entry]:
    entries = [
        _Entry(
            n,
            f"racetrack-database/tracks/{n}.csv",
            "centerline",
            "circuit",
            True,
            _RACETRACK.format(n),
        )
        for n in _CIRCUITS
    ]
    entries += [
        _Entry(n, f"tum-grto/{n}.csv", "centerline", "circuit", True, _GRTO.format(n))
        for n in ("berlin_2018", "modena_2019", "handling_track", "rounded_rectangle")
    ]
    entries.append(
        _Entry(
            "oval",
            "oval/oval.csv",
            "boundary",
            "circuit",
            True,
            "lapsim synthetic test oval (6 boundary-point pairs); MIT",
        )
    )
    amz, epfl = "fsae-cones/amz-fssim", "fsae-cones/epfl-track-database"
    eufs = "fsae-cones/eufs-sim"
    entries += [
        _Entry("fsg", f"{amz}/FSG.yaml", "cones", "fs", True, _AMZ.format("FSG")),
        _Entry("fsi", f"{amz}/FSI.yaml", "cones", "fs", True, _AMZ.format("FSI")),
        _Entry(
            "acceleration",
            f"{amz}/acceleration.yaml",
            "cones",
            "fs",
            False,
            _AMZ.format("acceleration"),
        ),
        _Entry(
            "skidpad",
            f"{epfl}/skidpad/skidpad_center_line.csv",
            "centerline",
            "fs",
            False,
            _EPFL.format("skidpad/skidpad_center_line.csv"),
        ),
        _Entry(
            "small_track",
            f"{eufs}/small_track.csv",
            "cones",
            "fs",
            True,
            _EUFS.format("small_track"),
        ),
        _Entry(
            "acceleration_eufs",
            f"{eufs}/acceleration.csv",
            "cones",
            "fs",
            False,
            _EUFS.format("acceleration"),
        ),
        _Entry(
            "acceleration_epfl",
            f"{epfl}/acceleration/acceleration_cones.csv",
            "cones",
            "fs",
            False,
            _EPFL.format("acceleration/acceleration_cones.csv"),
        ),
    ]
    for n in ("fsds_default", "fsds_competition_1"):
        entries.append(
            _Entry(
                n,
                f"{epfl}/{n}/{n}_cones.csv",
                "cones",
                "fs",
                True,
                _EPFL.format(f"{n}/{n}_cones.csv"),
            )
        )
        entries.append(
            _Entry(
                f"{n}_centerline",
                f"{epfl}/{n}/{n}_center_line.csv",
                "centerline",
                "fs",
                True,
                _EPFL.format(f"{n}/{n}_center_line.csv"),
            )
        )
    return entries


_CATALOG = {e.name.lower(): e for e in _entries()}


@dataclass(frozen=True, slots=True)
class TrackInfo:
    """Summary of a bundled track (lengths in metres, width = left + right)."""

    name: str
    kind: str
    closed: bool
    length_m: float
    width_min_m: float
    width_max_m: float
    source: str


def track_names() -> list[str]:
    """Names of the bundled tracks."""
    return [e.name for e in _CATALOG.values()]


def data_path(relative: str) -> FilePath:
    """Path of a file under ``lapsim/data/tracks``."""
    return FilePath(str(resources.files("lapsim").joinpath("data", "tracks", relative)))


def _read(path, reader: str, *, step, closed, name=None, source=None, kind=None) -> Track:
    if reader == "cones":
        from lapsim.io.cones import read_cone_track

        return read_cone_track(path, step=step, closed=closed, name=name, source=source)
    from lapsim.io.boundary_files import read_boundary_points_csv
    from lapsim.io.track_files import read_centerline_csv

    read = read_boundary_points_csv if reader == "boundary" else read_centerline_csv
    return read(path, step=step, closed=closed, name=name, source=source, kind=kind)


def reader_for(path: str | os.PathLike) -> str:
    """Which reader a file needs: ``"cones"``, ``"boundary"`` or ``"centerline"``."""
    from lapsim.io.track_files import read_text

    if FilePath(path).suffix.lower() in (".yaml", ".yml"):
        return "cones"
    _, text = read_text(path)
    first = next((line for line in text.splitlines() if line.strip()), "").lstrip("# ").lower()
    if first.startswith(("tag", "cone_type")):
        return "cones"
    return "boundary" if "x_left" in first else "centerline"


def load_track(
    name_or_path: str | os.PathLike, step: float | None = None, closed: bool | None = None
) -> Track:
    """Load a bundled track by name (case-insensitive) or a track file by path.

    Parameters
    ----------
    name_or_path : str or path-like
        A name from :func:`track_names` (e.g. "Monza", "berlin_2018", "fsg", "oval"), or a
        file: ``.yaml``/``.yml`` FSSIM cones; ``.csv`` with a ``tag``/``cone_type`` column:
        cones; ``x_left_m`` header: boundary points; otherwise centerline + widths.
    step : float, optional
        Station spacing; default 2 m for circuits and 0.5 m for Formula Student courses. [m]
    closed : bool, optional
        Override the closed/open decision.
    """
    found = _find(name_or_path)
    if isinstance(found, _Entry):
        return _read(
            data_path(found.path),
            found.reader,
            step=step,
            closed=found.closed if closed is None else closed,
            name=found.name,
            source=found.source,
            kind=found.kind,
        )
    return _read(found, reader_for(found), step=step, closed=closed)


def _find(name_or_path: str | os.PathLike) -> _Entry | FilePath:
    """The bundled track of a name (case-insensitive), or the path of an existing file."""
    if isinstance(name_or_path, str) and name_or_path.lower() in _CATALOG:
        return _CATALOG[name_or_path.lower()]
    path = FilePath(name_or_path)
    if not path.exists():
        text = str(name_or_path)
        if "/" in text or "\\" in text or path.suffix.lower() in (".csv", ".yaml", ".yml"):
            raise TrackError(f"{path.name or text}: track file not found ({text})")
        shown = repr(text) if len(text) <= 80 else repr(text[:77]) + "..."
        raise TrackError(
            f"unknown track {shown}: neither a bundled track nor a file; "
            f"available: {', '.join(track_names())}"
        )
    return path


def track_file(name_or_path: str | os.PathLike) -> FilePath:
    """The file :func:`load_track` reads for ``name_or_path`` (raises as it does for an unknown
    name or a missing file)."""
    found = _find(name_or_path)
    return data_path(found.path) if isinstance(found, _Entry) else found


def check_track(name_or_path: str | os.PathLike) -> None:
    """Raise the :class:`TrackError` of :func:`load_track` for an unknown name or a missing
    file, without reading anything: a command checks its ``--track`` before any work."""
    _find(name_or_path)


def list_tracks() -> list[TrackInfo]:
    """Summaries of every bundled track, loaded at its default step (computed on demand)."""
    import numpy as np

    infos = []
    for e in _CATALOG.values():
        track = load_track(e.name)
        width = track.width
        infos.append(
            TrackInfo(
                e.name,
                track.kind,
                track.closed,
                float(track.length),
                float(np.min(width)),
                float(np.max(width)),
                track.source,
            )
        )
    return infos
