"""A sweep's state on disk: its plan and the rows run so far, saved as they arrive, so that an
interrupted or killed sweep can be resumed (``lapsim sweep --resume``).

The state is one JSON file, :data:`STATE_FILE`, in the run's folder: ``{"lapsim_sweep_state":
2, "plan": {...}, "rows": [...], "sharing": {...}, "line": {...}}``. Its floats are written
exactly (JSON keeps every digit of a double; a failed point's NaN as ``NaN``), so a resumed
sweep's table and summary are those of a sweep run straight through. It is replaced whole
(written beside it, then moved over it), so a sweep killed at any moment leaves either the
previous state or the new one, never half a file. It is written at most every
:data:`SAVE_INTERVAL` seconds, and less often when writing it takes long (a large sweep), so
that saving never costs more than a small part of the run.

The plan (:func:`plan_record`) holds everything that makes the points and their laps: the
parameters and ranges, the design (samples, seed), the track and its step, the car (its
fields after ``--set``), the line and how the schedules are shared. A resumed sweep must have
the same plan: any difference is refused, naming what differs (:func:`read_state`).

Each row keeps its point's own gear schedule (as runs) beside its figures, and ``sharing``
the progress of the rounds that share them (:mod:`lapsim.studies.sweep_rounds`): the rows
hold the winners of the last whole round, so a resumed sweep continues from there to the same
table. ``line`` holds a line optimized for the sweep (the default minimum-curvature line of
the car as it is), so that a resumed sweep drives that line without optimizing it again
(:func:`earlier_line`).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from lapsim.errors import LapsimError

#: The state file in a sweep's run folder.
STATE_FILE = "sweep-state.json"
#: Format of the state file (2: rows with their schedules, the sharing rounds, the line).
STATE_FORMAT = 2
#: Least time between two saves of the state. [s]
SAVE_INTERVAL = 0.5
#: A save waits at least this many times as long as the last one took, so that saving a
#: large state stays a small part of the run.
SAVE_COST_FACTOR = 20.0

#: The flags that make each entry of the plan, for the messages.
_FLAGS = {
    "params": "--param",
    "samples": "--samples",
    "seed": "--seed",
    "points": "--param/--samples (the number of points)",
    "points_sha": "--param/--samples/--seed (the points)",
    "track": "--track",
    "track_sha": "--track (the track's geometry)",
    "step_m": "--step-m",
    "car": "--car",
    "car_sha": "--car/--set (the car's fields)",
    "line": "--line",
    "line_sha": "--line (the line's points)",
    "reoptimize_line": "--reoptimize-line",
    "schedules": "the sharing of gear schedules",
    "gears": "--gears",
}
#: Entries of the plan added since :data:`STATE_FORMAT` 2 began, with the value a state
#: written before them meant (a sweep then drove the driver model's gears).
_ADDED = {"gears": "driver"}


def _sha(*arrays: Any) -> str:
    digest = hashlib.sha1()
    for a in arrays:
        digest.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
    return digest.hexdigest()[:16]


def plan_record(
    *,
    axes: Sequence[Any],
    points: Sequence[Sequence[float]],
    samples: int | None,
    seed: int,
    track: Any,
    vehicle: Any,
    line: Any,
    reoptimize: str | None,
    schedules: str = "faster",
    gears: str = "driver",
) -> dict[str, Any]:
    """Everything that makes a sweep's points and laps, as plain JSON values (in the order in
    which a difference is reported: what the user gave before what it makes). ``line`` is
    the :class:`~lapsim.studies.line.StudyLine` driven (None with ``reoptimize``)."""
    car = json.dumps(vehicle.model_dump(mode="json"), sort_keys=True)
    return {
        "params": [{"param": a.param.path, "range": a.text} for a in axes],
        "samples": samples,
        "seed": seed if samples is not None else None,  # a grid does not use it
        "points": len(points),
        "points_sha": _sha(points),
        "track": track.name,
        "step_m": float(track.step),
        "track_sha": _sha(track.x, track.y, track.width_left, track.width_right),
        "car": vehicle.name,
        "car_sha": hashlib.sha1(car.encode()).hexdigest()[:16],
        "line": None if line is None else line.name,
        "line_sha": None if line is None else _sha(line.path.x, line.path.y),
        "reoptimize_line": reoptimize,
        "schedules": schedules,
        "gears": gears,
    }


def line_record(line: Any) -> dict[str, Any] | None:
    """What the state keeps of a line optimized for the sweep (None for another line)."""
    if line is None or not line.optimized or line.lam is None:
        return None
    return {"name": line.name, "status": line.status, "lambda": [float(x) for x in line.lam]}


def earlier_line(path: Path) -> dict[str, Any] | None:
    """The line an earlier sweep's state at ``path`` kept (:func:`line_record`), or None (no
    readable state, or no line in it): then the line is made again, and the plan check says
    whether it is the same."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    line = data.get("line") if isinstance(data, dict) else None
    if not isinstance(line, dict) or not isinstance(line.get("lambda"), list):
        return None
    return line


class StateWriter:
    """Keeps a sweep's rows and saves them with the plan to ``path`` as they arrive."""

    def __init__(
        self,
        path: Path,
        plan: dict[str, Any],
        rows: dict[int, dict[str, Any]],
        sharing: dict[str, Any] | None = None,
        line: dict[str, Any] | None = None,
    ):
        self.path = Path(path)
        self.plan = plan
        self.rows = dict(rows)  # index -> row
        self.sharing = sharing  # the rounds' progress (lapsim.studies.sweep_rounds.record)
        self.line = line  # line_record of the line driven
        self._saved = time.monotonic()
        self._took = 0.0
        self.saves = 0

    def add(self, index: int, row: dict[str, Any]) -> None:
        """A new row: saved now if the last save was long enough ago."""
        self.rows[index] = row
        wait = max(SAVE_INTERVAL, SAVE_COST_FACTOR * self._took)
        if time.monotonic() - self._saved >= wait:
            self.save()

    def shared(self, sharing: dict[str, Any], rows: dict[int, dict[str, Any]]) -> None:
        """A whole round of the sharing: its progress and the rows it changed, saved now."""
        self.sharing = sharing
        self.rows.update(rows)
        self.save()

    def save(self) -> None:
        """Write the state now (atomically: beside the file, then moved over it)."""
        from lapsim.io.atomic import atomic_path

        started = time.monotonic()
        data = {
            "lapsim_sweep_state": STATE_FORMAT,
            "plan": self.plan,
            "rows": [self.rows[i] for i in sorted(self.rows)],
            "sharing": self.sharing,
            "line": self.line,
        }
        with atomic_path(self.path) as tmp:
            tmp.write_text(json.dumps(data) + "\n", encoding="utf-8")
        self._saved = time.monotonic()
        self._took = self._saved - started
        self.saves += 1


class Earlier(NamedTuple):
    """What an earlier sweep's state holds: its rows by index, and the rounds' progress."""

    rows: dict[int, dict[str, Any]]
    sharing: dict[str, Any] | None


def read_state(path: Path, plan: dict[str, Any], columns: Sequence[str], shown: str) -> Earlier:
    """The rows of an earlier sweep's state at ``path`` (by index) and the progress of its
    sharing rounds, after checking that its plan is ``plan`` and its rows have ``columns``.
    ``shown`` names the folder in messages."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise LapsimError(f"--resume: cannot read {shown}/{STATE_FILE}: {exc}") from None
    if not isinstance(data, dict) or data.get("lapsim_sweep_state") != STATE_FORMAT:
        raise LapsimError(
            f"--resume: {shown}/{STATE_FILE} is not a sweep state of this lapsim (format "
            f"{data.get('lapsim_sweep_state') if isinstance(data, dict) else None!r}, expected "
            f"{STATE_FORMAT})"
        )
    before = data.get("plan")
    if not isinstance(before, dict):
        raise LapsimError(f"--resume: {shown}/{STATE_FILE} holds no plan")
    for key, now in plan.items():
        was = before.get(key, _ADDED.get(key))
        if was != now:
            raise LapsimError(
                f"--resume: the sweep in {shown} was planned with another {_FLAGS.get(key, key)}"
                f" ({_said(was)}; now {_said(now)}): give the options it was started with, or "
                "another --out"
            )
    rows: dict[int, dict[str, Any]] = {}
    count = int(plan["points"])
    for row in data.get("rows") or []:
        point = row.get("point") if isinstance(row, dict) else None
        if (
            not isinstance(point, int)
            or not 1 <= point <= count
            or point - 1 in rows
            or sorted(row) != sorted(columns)
        ):
            raise LapsimError(
                f"--resume: {shown}/{STATE_FILE} is damaged (a row {_said(row)[:80]}); give "
                "another --out"
            )
        rows[point - 1] = row
    sharing = data.get("sharing")
    if sharing is not None and not (
        isinstance(sharing, dict)
        and {"rounds", "pending", "complete", "laps", "refused"} <= set(sharing)
    ):
        raise LapsimError(f"--resume: {shown}/{STATE_FILE} is damaged (its sharing rounds)")
    return Earlier(rows, sharing)


def _said(value: Any) -> str:
    if isinstance(value, list) and value and isinstance(value[0], dict) and "param" in value[0]:
        return " ".join(f"{v.get('param')}={v.get('range')}" for v in value)
    if isinstance(value, float) and math.isfinite(value):
        return f"{value:g}"
    return "none" if value is None else str(value)


__all__ = [
    "STATE_FILE",
    "Earlier",
    "StateWriter",
    "earlier_line",
    "line_record",
    "plan_record",
    "read_state",
]
