"""Formula Student cone maps: read them and turn them into a :class:`~lapsim.track.track.Track`.

Formats (x, y in metres):

- AMZ FSSIM YAML: ``cones_left``, ``cones_right``, ``cones_orange``, ``cones_orange_big``
  (lists of ``[x, y]``), ``starting_pose_front_wing`` (``[x, y, yaw]``), ``tk_device`` (timing
  line ends, ``[x, y]`` pairs: one pair = start/finish line, two pairs = start and finish).
- EUFS CSV: ``tag,x,y,direction,...``; tags blue, yellow, orange, big_orange, car_start
  (``direction`` = heading [rad]), midpoint (ignored).
- EPFL CSV: ``cone_type,X,Y,Z,std_X,std_Y,std_Z,right,left``; types blue, yellow, big_orange,
  small_orange.

Blue cones are the left boundary, yellow the right. File order is not trusted: each side is
ordered into a chain by walking from the cone nearest the start line to the nearest cone
ahead, refusing jumps longer than 3 times the typical spacing. Both chains close on
themselves: a circuit; otherwise an open course (acceleration), which runs from the start
line to the finish line (``tk_device`` or the two groups of big orange cones), with orange
and big orange cones joining the side they lie on.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np

from lapsim.errors import TrackError
from lapsim.io.boundary_files import track_from_boundaries
from lapsim.io.text import MAX_TABLE_BYTES, MAX_YAML_BYTES, check_row_count, read_text_file
from lapsim.io.track_files import MAX_COORDINATE, display_name
from lapsim.track.track import Track, default_step

_JUMP_FACTOR = 3.0  # a chain step may be at most this times the typical cone spacing
_GROUP_LINK = 6.0  # [m] big orange cones this close belong to the same timing line

#: Most cones a map may hold (real Formula Student maps have a few hundred). [-]
MAX_CONES = 10_000
#: Deepest nesting of lists and mappings in a cone YAML (a cone map needs 3). [-]
MAX_YAML_DEPTH = 8
#: Most YAML nodes read (4 per cone, plus a little). [-]
MAX_YAML_NODES = 5 * MAX_CONES + 1000
#: Cones closer than this to another one are the same cone listed twice. [m]
DUPLICATE_TOLERANCE = 0.01
#: More cones than this within DUPLICATE_TOLERANCE of one cone is a broken map, not repeats.
MAX_STACKED = 8


def _kdtree(points):
    from scipy.spatial import cKDTree

    return cKDTree(points)


def _yaml_data(text: str, name: str):
    """Parse a cone-map YAML safely: no anchors or aliases (an alias bomb is refused before it
    expands), at most MAX_YAML_DEPTH levels of nesting and MAX_YAML_NODES nodes."""
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    depth = nodes = 0
    try:
        for event in yaml.parse(text, Loader=loader):
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
                line = event.start_mark.line + 1 if event.start_mark else "?"
                raise TrackError(
                    f"{name} line {line}: YAML anchors and aliases (& and *) are not "
                    "accepted in a cone map; write the values out"
                )
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > MAX_YAML_DEPTH:
                    line = event.start_mark.line + 1 if event.start_mark else "?"
                    raise TrackError(
                        f"{name} line {line}: YAML nesting deeper than "
                        f"{MAX_YAML_DEPTH} levels; a cone map needs 3"
                    )
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
            if isinstance(
                event, (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent)
            ):
                nodes += 1
                if nodes > MAX_YAML_NODES:
                    raise TrackError(
                        f"{name}: more than {MAX_YAML_NODES} YAML values; a cone map "
                        f"has at most {MAX_CONES} cones"
                    )
        return yaml.load(text, Loader=loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise TrackError(f"{name}{where}: not valid YAML ({problem})") from None


@dataclass(frozen=True, slots=True, eq=False)
class ConeMap:
    """Cones by colour, ``(k, 2)`` arrays [m], plus the optional start pose and timing line.

    ``start_pose`` is ``(x, y, yaw)`` [m, m, rad]; ``timing`` the timing-line end points
    ``(2 or 4, 2)`` [m]; ``label`` the file name (for messages).
    """

    blue: np.ndarray
    yellow: np.ndarray
    orange: np.ndarray
    big_orange: np.ndarray
    start_pose: np.ndarray | None
    timing: np.ndarray | None
    label: str


def _xy(values, label: str, key: str) -> np.ndarray:
    try:
        arr = np.array(values if values is not None else [], dtype=float)
    except (TypeError, ValueError, OverflowError):
        arr = np.zeros((0, 3))
    if arr.size == 0 and arr.ndim == 1:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise TrackError(f"{label}: {key} must be a list of [x, y] pairs of numbers")
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise TrackError(f"{label}: {key}[{i}] contains a value that is not a finite number")
    big = np.flatnonzero(np.any(np.abs(arr) > MAX_COORDINATE, axis=1))
    if big.size:
        raise TrackError(
            f"{label}: {key}[{int(big[0])}] is out of range; coordinates must be "
            f"within +-{MAX_COORDINATE:g} m"
        )
    if len(arr) > MAX_CONES:
        raise TrackError(
            f"{label}: {key} has {len(arr)} cones, more than the {MAX_CONES} a cone map may have"
        )
    return arr


def read_fssim_yaml(path: str | os.PathLike) -> ConeMap:
    """Read an AMZ FSSIM track YAML."""
    name, text = read_text_file(path, max_bytes=MAX_YAML_BYTES, kind="cone map")
    data = _yaml_data(text, name)
    if not isinstance(data, dict) or "cones_left" not in data or "cones_right" not in data:
        raise TrackError(f"{name}: expected the keys cones_left and cones_right")
    pose = data.get("starting_pose_front_wing")
    if pose is not None:
        try:
            pose = np.array(pose, dtype=float).reshape(-1)[:3]
        except (TypeError, ValueError, OverflowError):
            pose = np.zeros(0)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise TrackError(f"{name}: starting_pose_front_wing must be [x, y, yaw] numbers")
    timing = data.get("tk_device")
    return ConeMap(
        blue=_xy(data["cones_left"], name, "cones_left"),
        yellow=_xy(data["cones_right"], name, "cones_right"),
        orange=_xy(data.get("cones_orange"), name, "cones_orange"),
        big_orange=_xy(data.get("cones_orange_big"), name, "cones_orange_big"),
        start_pose=pose,
        timing=None if not timing else _xy(timing, name, "tk_device"),
        label=name,
    )


def _read_cone_text(path) -> tuple[str, str]:
    name, text = read_text_file(path, max_bytes=MAX_TABLE_BYTES, kind="cone map")
    check_row_count(text, name, MAX_CONES + 100)
    return name, text


def _read_tagged_csv(path, tag_col: str, x_col: str, y_col: str, aliases: dict) -> ConeMap:
    name, text = _read_cone_text(path)
    reader = csv.reader(io.StringIO(text))
    try:
        fields = [f.strip() for f in next(reader, [])]
        if not {tag_col, x_col, y_col} <= set(fields):
            shown = ", ".join(fields[:12]) + (", ..." if len(fields) > 12 else "")
            raise TrackError(
                f"{name}: expected the columns {tag_col}, {x_col}, {y_col}, got [{shown[:200]}]"
            )
        return _tagged_rows(reader, fields, name, tag_col, x_col, y_col, aliases)
    except csv.Error as exc:
        raise TrackError(f"{name} line {reader.line_num}: not a valid CSV row ({exc})") from None


def _tagged_rows(reader, fields, name, tag_col, x_col, y_col, aliases) -> ConeMap:
    from lapsim.io.text import number_hint, parse_number

    groups: dict[str, list] = {k: [] for k in ("blue", "yellow", "orange", "big_orange")}
    index = {f: i for i, f in reversed(list(enumerate(fields)))}  # the first of a repeated name
    t, cols = index[tag_col], (x_col, y_col)
    d = index.get("direction")
    pose = None
    for row in reader:
        if len(row) <= t:
            continue
        tag = row[t].strip()
        tag = aliases.get(tag, tag)
        if tag not in groups and tag != "car_start":
            continue
        lineno = reader.line_num
        xy = []
        for col in cols:
            i = index[col]
            token = row[i].strip() if i < len(row) else ""
            if token == "":
                raise TrackError(f"{name} row {lineno}: {col} is missing")
            value = parse_number(token)
            if value is None:
                shown = repr(token) if len(token) <= 40 else repr(token[:37]) + "..."
                raise TrackError(
                    f"{name} row {lineno}: {col} must be a number, got {shown}{number_hint(token)}"
                )
            if abs(value) > MAX_COORDINATE:
                raise TrackError(
                    f"{name} row {lineno}: {col} = {token} is out of range; "
                    f"coordinates must be within +-{MAX_COORDINATE:g} m"
                )
            xy.append(value)
        if tag == "car_start":
            text = row[d].strip() if d is not None and d < len(row) else ""
            yaw = parse_number(text or "0")
            if yaw is None or abs(yaw) > 100:
                raise TrackError(
                    f"{name} row {lineno}: direction must be a heading in radians, got {text!r}"
                )
            pose = np.array([xy[0], xy[1], yaw])
        else:
            groups[tag].append(xy)
    blue, yellow, orange, big = (np.array(groups[k], dtype=float).reshape(-1, 2) for k in groups)
    return ConeMap(blue, yellow, orange, big, start_pose=pose, timing=None, label=name)


def read_eufs_csv(path: str | os.PathLike) -> ConeMap:
    """Read an EUFS / FSDS cone CSV (``tag,x,y,direction,...``)."""
    return _read_tagged_csv(path, "tag", "x", "y", {})


def read_epfl_cones_csv(path: str | os.PathLike) -> ConeMap:
    """Read an EPFL track_database cone CSV (``cone_type,X,Y,Z,...``)."""
    return _read_tagged_csv(path, "cone_type", "X", "Y", {"small_orange": "orange"})


def read_cone_map(path: str | os.PathLike) -> ConeMap:
    """Read any supported cone map, chosen by extension and header."""
    suffix = FilePath(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return read_fssim_yaml(path)
    name, text = _read_cone_text(path)
    first = text.lstrip().split("\n", 1)[0].lower()
    if first.startswith("cone_type"):
        return read_epfl_cones_csv(path)
    if first.startswith("tag"):
        return read_eufs_csv(path)
    raise TrackError(
        f"{name}: not a cone map (expected YAML, or a CSV starting with tag or cone_type)"
    )


def _unique(
    points: np.ndarray, tol: float = DUPLICATE_TOLERANCE, label: str = "", side: str = ""
) -> np.ndarray:
    """Drop cones that repeat an earlier one within ``tol`` [m] (maps often list the first
    cone again at the end). Exact repeats go first (sorting, no pairwise search); near repeats
    are found among each cone's nearest neighbours in a KD-tree, so the cost stays
    ``O(k log k)`` whatever the file holds; more than MAX_STACKED cones piled within ``tol`` of
    one cone is refused as a broken map."""
    if len(points) < 2:
        return points
    _, first = np.unique(points, axis=0, return_index=True)
    points = points[np.sort(first)]
    k = min(len(points), MAX_STACKED + 1)
    dist, idx = _kdtree(points).query(points, k=k, distance_upper_bound=tol)
    if k == MAX_STACKED + 1 and np.any(np.isfinite(dist[:, -1])):
        i = int(np.flatnonzero(np.isfinite(dist[:, -1]))[0])
        x, y = points[i]
        raise TrackError(
            f"{label}: more than {MAX_STACKED} {side} cones within {tol:g} m of "
            f"({x:.2f}, {y:.2f}); a cone map lists each cone once"
        )
    n = len(points)
    drop = np.zeros(n, dtype=bool)
    for col in range(1, k):  # a cone goes when an earlier cone within tol is kept
        j = idx[:, col]
        near = (j < n) & np.isfinite(dist[:, col])
        earlier = near & (np.where(near, j, n) < np.arange(n))
        drop |= earlier
    return points[~drop]


def _spacing(points: np.ndarray) -> float:
    d, _ = _kdtree(points).query(points, k=2)
    return float(np.median(d[:, 1]))


def order_chain(points: np.ndarray, start: np.ndarray, forward: np.ndarray, label: str, side: str):
    """Order cones into a chain by walking to the nearest cone ahead.

    Parameters
    ----------
    points : ndarray, shape (k, 2)
        Cones of one side, any order. [m]
    start : ndarray, shape (2,)
        The walk starts at the cone nearest to this point. [m]
    forward : ndarray, shape (2,)
        Driving direction there (unit). [-]

    Returns
    -------
    chain : ndarray, shape (k, 2)
        All cones in driving order. [m]
    closes : bool
        Whether the chain's end is within one allowed jump of its start.
    """
    points = _unique(points, label=label, side=side)
    k = len(points)
    if k < 3:
        raise TrackError(f"{label}: need at least 3 distinct {side} cones, got {k}")
    tree = _kdtree(points)
    max_jump = _JUMP_FACTOR * _spacing(points)
    first = int(tree.query(start)[1])
    visited = np.zeros(k, dtype=bool)
    visited[first] = True

    def walk(i: int, direction: np.ndarray) -> list[int]:
        path: list[int] = []
        while True:
            dist, idx = tree.query(points[i], k=min(k, 10), distance_upper_bound=max_jump)
            best, score = -1, np.inf
            for d, j in zip(np.atleast_1d(dist), np.atleast_1d(idx), strict=True):
                if j >= k or visited[j] or d <= 0:
                    continue
                cos = float(np.dot(points[j] - points[i], direction)) / d
                if cos > -0.2 and d * (2.0 - cos) < score:
                    best, score = int(j), d * (2.0 - cos)
            if best < 0:
                return path
            direction = (points[best] - points[i]) / np.hypot(*(points[best] - points[i]))
            visited[best] = True
            path.append(best)
            i = best

    ahead = walk(first, forward)
    behind = walk(first, -forward) if not visited.all() else []
    order = behind[::-1] + [first] + ahead
    if len(order) < k:
        stop = points[order[-1]]
        rest = points[~visited]
        gap = float(np.min(np.hypot(*(rest - stop).T)))
        raise TrackError(
            f"{label}: cannot order the {side} cones into one chain: it stops after {len(order)} "
            f"of {k} cones at ({stop[0]:.1f}, {stop[1]:.1f}); the nearest cone left is {gap:.1f} m "
            f"away, more than {max_jump:.1f} m (3 times the typical spacing)"
        )
    chain = points[order]
    closes = bool(len(chain) > 3 and np.hypot(*(chain[-1] - chain[0])) <= max_jump and not behind)
    return chain, closes


def _segments_cross(a: np.ndarray, b: np.ndarray) -> bool:
    a0, a1, b0, b1 = a[:-1, None], a[1:, None], b[None, :-1], b[None, 1:]

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    hit = (orient(a0, a1, b0) * orient(a0, a1, b1) < 0) & (
        orient(b0, b1, a0) * orient(b0, b1, a1) < 0
    )
    return bool(hit.any())


def _lines(cones: ConeMap) -> list[np.ndarray]:
    """Timing line midpoints: from ``tk_device`` pairs, else groups of big orange cones."""
    if cones.timing is not None and len(cones.timing) >= 2:
        pairs = cones.timing[: 2 * (len(cones.timing) // 2)].reshape(-1, 2, 2)
        return [p.mean(axis=0) for p in pairs]
    big = cones.big_orange
    if len(big) == 0:
        return []
    from scipy.sparse.csgraph import connected_components

    tree = _kdtree(big)
    graph = tree.sparse_distance_matrix(tree, _GROUP_LINK, output_type="coo_matrix")
    count, labels = connected_components(graph, directed=False)
    return [big[labels == g].mean(axis=0) for g in range(count)]


def _forward_at(cones: ConeMap, point: np.ndarray) -> np.ndarray:
    """Driving direction near ``point``: blue on the left, yellow on the right."""
    b = cones.blue[np.argmin(np.hypot(*(cones.blue - point).T))]
    y = cones.yellow[np.argmin(np.hypot(*(cones.yellow - point).T))]
    n = (b - y) / max(np.hypot(*(b - y)), 1e-9)
    return np.array([n[1], -n[0]])


def _side_of(points: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """+1 where a point lies left of the provisional middle line, -1 right."""
    mid = 0.5 * (left + right[_kdtree(right).query(left)[1]])
    tangent = np.gradient(mid, axis=0)
    j = _kdtree(mid).query(points)[1]
    rel = points - mid[j]
    return np.sign(tangent[j, 0] * rel[:, 1] - tangent[j, 1] * rel[:, 0])


def track_from_cones(
    cones: ConeMap,
    *,
    step: float | None = None,
    closed: bool | None = None,
    name: str | None = None,
    source: str | None = None,
) -> Track:
    """Build a Track from a cone map (see the module docstring for the method).

    Parameters
    ----------
    cones : ConeMap
        From one of the readers.
    step : float, optional
        Station spacing, default 0.5 m. [m]
    closed : bool, optional
        Force a circuit or an open course; default: decided from the chains.
    name, source : str, optional
        Default: the file stem and the file name.
    """
    label = cones.label
    if len(cones.blue) < 3 or len(cones.yellow) < 3:
        raise TrackError(
            f"{label}: cannot pair the sides: need at least 3 blue (left) and 3 yellow (right) "
            f"cones, got {len(cones.blue)} blue and {len(cones.yellow)} yellow"
        )
    lines = _lines(cones)
    if lines:
        start = lines[0]
    elif cones.start_pose is not None:
        start = cones.start_pose[:2]
    else:
        start = cones.blue[0]
    if cones.start_pose is not None and len(lines) > 1:
        origin = cones.start_pose[:2]
        lines.sort(key=lambda p: np.hypot(*(p - origin)))
        start = lines[0]
    forward = _forward_at(cones, start)
    if cones.start_pose is not None:
        yaw = cones.start_pose[2]
        if np.dot(forward, [np.cos(yaw), np.sin(yaw)]) < 0:
            raise TrackError(
                f"{label}: cannot pair the sides: seen from the car's start pose the blue cones "
                "are on the right and the yellow ones on the left (blue must be left)"
            )
    elif len(lines) > 1 and np.dot(lines[1] - lines[0], forward) < 0:
        lines = lines[::-1]
        start = lines[0]
        forward = _forward_at(cones, start)
    left, left_closes = order_chain(cones.blue, start, forward, label, "blue (left)")
    right, right_closes = order_chain(cones.yellow, start, forward, label, "yellow (right)")
    if closed is None:
        closed = left_closes and right_closes
    finish = None
    if not closed:
        extra = np.vstack([cones.orange, cones.big_orange])
        if len(extra):
            side = _side_of(extra, left, right)
            left, _ = order_chain(np.vstack([left, extra[side > 0]]), start, forward, label, "left")
            right, _ = order_chain(
                np.vstack([right, extra[side < 0]]), start, forward, label, "right"
            )
        finish = lines[1] if len(lines) > 1 else None
    if _segments_cross(
        np.vstack([left, left[:1]]) if closed else left,
        np.vstack([right, right[:1]]) if closed else right,
    ):
        raise TrackError(
            f"{label}: cannot pair the sides: the ordered blue and yellow cone chains cross "
            "each other (the chain jumps across the track)"
        )
    return track_from_boundaries(
        left,
        right,
        closed=bool(closed),
        step=step or default_step("fs"),
        name=name or display_name(label),
        source=source or label,
        kind="fs",
        label=label,
        start=start,
        finish=finish,
    )


def read_cone_track(
    path: str | os.PathLike,
    *,
    step: float | None = None,
    closed: bool | None = None,
    name: str | None = None,
    source: str | None = None,
) -> Track:
    """Read a cone map file and build its Track (see :func:`track_from_cones`)."""
    return track_from_cones(read_cone_map(path), step=step, closed=closed, name=name, source=source)
