"""GPS logs in NRK's Nordland format, and positions interpolated to frame times.

The format (NRK's GPS logs of the Nordland recordings; the embedded dataset writes the same):

    tid,lat,lon,speed,course,alt
    5380000,6343678,1040109,0,17807,1270

All fields are integers. ``tid`` is the time of day as HHMMSScc (hours without a leading zero,
centiseconds last: 5380000 = 05:38:00.00); ``lat``/``lon`` are degrees times 1e5
(6343678 = 63.43678 N). Speed, course and altitude are read for validity only; their units are
not documented. Lines may end in CR (old Mac), LF or CRLF.

Field data is messy. Every defect is counted in ``GpsLog.counts`` and reported with
``warnings.warn`` (category :class:`GpsLogWarning`) and a logging line; none is fatal, and no
position is invented:

- ``malformed_row``: not six numeric fields (e.g. ``322.28,-0.36,1.41,0,,``): dropped.
- ``decimal_row``: six numbers, but not all integers (e.g. ``4401,1340,0,0.62,-3.65,0``): dropped,
  the format has no decimals and such a row is not a record of it.
- ``invalid_time``: ``tid`` is not a time of day (minutes or seconds over 59, hours over 23): dropped.
- ``position_out_of_range``: latitude beyond +-90 or longitude beyond +-180 degrees: dropped.
- ``no_fix``: latitude and longitude both exactly 0 (a receiver without a fix): dropped.
- ``backwards_time``: earlier than the last kept row: dropped. The clock, not the position, is
  what is wrong, and a log that runs backwards cannot be interpolated; the kept rows are
  strictly increasing in time.
- ``repeated_time``: the same time as the last kept row: dropped (the first one is kept).
- ``midnight_rollover``: the time of day falls by more than 12 hours from the last kept row: the
  clock is taken to have passed midnight, one day is added, and the row is kept. After a
  roll-over, a time of day more than 12 hours ahead of the last kept row belongs to the previous
  day (a step back across midnight) and counts as ``backwards_time``.
- ``gap``: kept rows further apart than ``gap_warn_s`` (tunnels, outages): kept, counted; the
  longest is ``GpsLog.max_gap_s``. :func:`interpolate_positions` never bridges a gap longer than
  its ``max_gap_s``.
- ``position_jump``: consecutive kept rows implying more than ``jump_warn_mps`` metres per second
  (often the first fix after a tunnel): kept, counted, for the user to judge.

Positions in metres come from a local azimuthal equidistant projection (pyproj, WGS84) centred
on an origin: x east, y north. Distances from the origin are exact geodesic distances, and
within 500 km of it distances between nearby points are correct to better than 0.1 %
(Trondheim to Bodo, 470 km: 0.07 % at worst). Traversals to be compared must use the same origin.
"""

from __future__ import annotations

import logging
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyproj

from placebench.errors import InputError

HEADER = "tid,lat,lon,speed,course,alt"
UNITS_PER_DEGREE = 100_000
SECONDS_PER_DAY = 86_400.0

DROPPED_KINDS = (
    "malformed_row",
    "decimal_row",
    "invalid_time",
    "position_out_of_range",
    "no_fix",
    "backwards_time",
    "repeated_time",
)
KEPT_KINDS = ("midnight_rollover", "gap", "position_jump")
WARNING_KINDS = DROPPED_KINDS + KEPT_KINDS

DESCRIPTIONS = {
    "malformed_row": "malformed rows (not six numeric fields) dropped",
    "decimal_row": "rows with decimals in an integer format dropped",
    "invalid_time": "rows whose tid is not a time of day dropped",
    "position_out_of_range": "rows with latitude/longitude out of range dropped",
    "no_fix": "rows at latitude 0, longitude 0 (no fix) dropped",
    "backwards_time": "rows whose time runs backwards dropped",
    "repeated_time": "rows repeating the previous time dropped",
    "midnight_rollover": "midnight roll-overs (a day added to the clock)",
    "gap": "gaps between fixes",
    "position_jump": "jumps between consecutive fixes faster than the plausible speed (kept)",
}

INTEGER = re.compile(r"[+-]?\d+")
NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")

logger = logging.getLogger(__name__)


class GpsLogWarning(UserWarning):
    """A counted defect in a GPS log (see :mod:`placebench.data.gps`)."""


@dataclass(frozen=True)
class GpsLog:
    """The valid rows of a GPS log.

    Attributes
    ----------
    time_s : float64 (N,), strictly increasing seconds since midnight of the log's first day.
    lat_deg, lon_deg : float64 (N,), WGS84 degrees.
    line : int64 (N,), the line number of each row in the file (the header is line 1).
    source : the file it was read from.
    counts : number of rows or events of each kind in ``WARNING_KINDS`` (zeros included).
    n_rows : data rows in the file (blank lines not counted).
    max_gap_s : longest interval between kept rows (0 for a single row).
    """

    time_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    line: np.ndarray
    source: str
    counts: dict[str, int] = field(default_factory=dict)
    n_rows: int = 0
    max_gap_s: float = 0.0

    def __len__(self) -> int:
        return len(self.time_s)


@dataclass(frozen=True)
class Positions:
    """Positions at requested times; NaN where there is none.

    Attributes
    ----------
    time_s : float64 (M,), the requested times on the log's clock.
    lat_deg, lon_deg : float64 (M,).
    x_m, y_m : float64 (M,), metres east and north of ``origin_deg``.
    origin_deg : (latitude, longitude) of the projection's centre.
    max_gap_s : the gap limit used.
    counts : ``requested``, ``positioned``, ``outside_log`` (before the first or after the last
        fix, or NaN time), ``in_gap`` (between fixes further apart than ``max_gap_s``).
    """

    time_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    origin_deg: tuple[float, float]
    max_gap_s: float
    counts: dict[str, int]

    @property
    def valid(self) -> np.ndarray:
        """bool (M,): True where a position exists."""
        return np.isfinite(self.x_m)

    @property
    def xy(self) -> np.ndarray:
        """float64 (M, 2): x east, y north in metres (NaN rows where no position)."""
        return np.column_stack([self.x_m, self.y_m])


def parse_tid(tid: int) -> float | None:
    """Seconds since midnight of an HHMMSScc time of day, or None if it is not one."""
    if tid < 0:
        return None
    hours, rest = divmod(tid, 1_000_000)
    minutes, rest = divmod(rest, 10_000)
    seconds, centis = divmod(rest, 100)
    if hours > 23 or minutes > 59 or seconds > 59:
        return None
    return hours * 3600 + minutes * 60 + seconds + centis / 100


def _classify(fields: list[str]) -> str | list[int]:
    """The row's six integers, or the kind of defect that disqualifies it."""
    if len(fields) != 6 or not all(NUMBER.fullmatch(f.strip()) for f in fields):
        return "malformed_row"
    if not all(INTEGER.fullmatch(f.strip()) for f in fields):
        return "decimal_row"
    return [int(f) for f in fields]


def read_gps_log(
    path: str | Path, *, gap_warn_s: float = 1.5, jump_warn_mps: float = 100.0
) -> GpsLog:
    """Read a GPS log in NRK's format, dropping and counting defective rows.

    Parameters
    ----------
    path : the CSV file.
    gap_warn_s : intervals between kept rows longer than this are counted as ``gap``.
    jump_warn_mps : consecutive rows implying a faster speed are counted as ``position_jump``.

    Returns a :class:`GpsLog`; raises InputError naming the file if it is missing, its header
    is not ``tid,lat,lon,speed,course,alt``, or it has no valid row.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such GPS log")
    text = path.read_bytes().decode("utf-8", errors="replace").lstrip("\ufeff")
    lines = text.splitlines()
    header = lines[0].strip() if lines else ""
    if header.replace(" ", "") != HEADER:
        shown = header[:60] if header else "an empty file"
        raise InputError(path, f"GPS log header is {shown!r}, expected {HEADER!r}")

    counts = dict.fromkeys(WARNING_KINDS, 0)
    times, lats, lons, line_numbers = [], [], [], []
    n_rows, day, last_tod = 0, 0, None
    for number, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        n_rows += 1
        row = _classify(raw.split(","))
        if isinstance(row, str):
            counts[row] += 1
            continue
        tid, lat, lon = row[0], row[1] / UNITS_PER_DEGREE, row[2] / UNITS_PER_DEGREE
        tod = parse_tid(tid)
        if tod is None:
            counts["invalid_time"] += 1
            continue
        if abs(lat) > 90 or abs(lon) > 180:
            counts["position_out_of_range"] += 1
            continue
        if row[1] == 0 and row[2] == 0:
            counts["no_fix"] += 1
            continue
        rollover = last_tod is not None and tod < last_tod - SECONDS_PER_DAY / 2
        # a time of day far ahead of the last one, after midnight, is a step back into the old day
        before_midnight = day > 0 and tod > last_tod + SECONDS_PER_DAY / 2
        t = tod + (day + rollover - before_midnight) * SECONDS_PER_DAY
        if times and t < times[-1]:
            counts["backwards_time"] += 1
            continue
        if times and t == times[-1]:
            counts["repeated_time"] += 1
            continue
        if rollover:
            counts["midnight_rollover"] += 1
            day += 1
        last_tod = tod
        times.append(t)
        lats.append(lat)
        lons.append(lon)
        line_numbers.append(number)

    if not times:
        found = ", ".join(f"{counts[k]} {k}" for k in DROPPED_KINDS if counts[k]) or "no data rows"
        raise InputError(path, f"GPS log has no valid rows ({found})")

    time_s = np.asarray(times, dtype=np.float64)
    lat_deg = np.asarray(lats, dtype=np.float64)
    lon_deg = np.asarray(lons, dtype=np.float64)
    steps = np.diff(time_s)
    counts["gap"] = int(np.sum(steps > gap_warn_s))
    if len(time_s) > 1:
        _, _, metres = pyproj.Geod(ellps="WGS84").inv(lon_deg[:-1], lat_deg[:-1], lon_deg[1:], lat_deg[1:])
        counts["position_jump"] = int(np.sum(np.asarray(metres) > jump_warn_mps * steps))

    log = GpsLog(
        time_s=time_s,
        lat_deg=lat_deg,
        lon_deg=lon_deg,
        line=np.asarray(line_numbers, dtype=np.int64),
        source=str(path),
        counts=counts,
        n_rows=n_rows,
        max_gap_s=float(steps.max()) if len(steps) else 0.0,
    )
    _report(log, gap_warn_s)
    return log


def _report(log: GpsLog, gap_warn_s: float) -> None:
    for kind in WARNING_KINDS:
        count = log.counts[kind]
        if not count:
            continue
        detail = f" longer than {gap_warn_s:g} s (longest {log.max_gap_s:g} s; never interpolated across)" if kind == "gap" else ""
        message = f"{log.source}: {count} {DESCRIPTIONS[kind]}{detail}"
        logger.warning(message)
        warnings.warn(message, GpsLogWarning, stacklevel=3)


def local_xy(
    lat_deg: np.ndarray, lon_deg: np.ndarray, *, origin_deg: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Project WGS84 degrees to metres east (x) and north (y) of ``origin_deg`` = (lat, lon).

    Azimuthal equidistant projection by pyproj; NaN in, NaN out. Returns two float64 arrays of
    the input's shape.
    """
    lat0, lon0 = (float(v) for v in origin_deg)
    if not (abs(lat0) <= 90 and abs(lon0) <= 180):
        raise ValueError(f"origin_deg must be (latitude, longitude) in degrees, got {origin_deg!r}")
    projection = pyproj.CRS.from_proj4(f"+proj=aeqd +lat_0={lat0!r} +lon_0={lon0!r} +datum=WGS84 +units=m")
    transformer = pyproj.Transformer.from_crs("EPSG:4326", projection, always_xy=True)
    lat = np.asarray(lat_deg, dtype=np.float64)
    lon = np.asarray(lon_deg, dtype=np.float64)
    x, y = transformer.transform(lon, lat)
    return np.asarray(x, dtype=np.float64).reshape(lat.shape), np.asarray(y, dtype=np.float64).reshape(lat.shape)


def interpolate_positions(
    log: GpsLog,
    times_s: np.ndarray,
    *,
    max_gap_s: float = 3.0,
    origin_deg: tuple[float, float] | None = None,
) -> Positions:
    """Positions at ``times_s`` (float (M,), seconds on the log's clock), linear between fixes.

    A time gets no position (NaN) when it lies before the first or after the last fix, or
    between two fixes more than ``max_gap_s`` apart; a time exactly on a fix takes that fix.
    ``origin_deg`` (lat, lon) centres the metric projection; None uses the log's first fix.
    """
    if not (max_gap_s > 0):
        raise ValueError(f"max_gap_s must be positive, got {max_gap_s!r}")
    times = np.asarray(times_s, dtype=np.float64)
    if times.ndim != 1:
        raise ValueError(f"times_s must be one-dimensional, got shape {times.shape}")
    if origin_deg is None:
        origin_deg = (float(log.lat_deg[0]), float(log.lon_deg[0]))
    origin_deg = (float(origin_deg[0]), float(origin_deg[1]))

    fixes = log.time_s
    inside = (times >= fixes[0]) & (times <= fixes[-1])
    after = np.clip(np.searchsorted(fixes, times, side="left"), 0, len(fixes) - 1)
    before = np.clip(after - 1, 0, len(fixes) - 1)
    on_fix = fixes[after] == times
    bridged = (fixes[after] - fixes[before]) <= max_gap_s
    positioned = inside & (on_fix | bridged)

    lat = np.where(positioned, np.interp(times, fixes, log.lat_deg), np.nan)
    lon = np.where(positioned, np.interp(times, fixes, log.lon_deg), np.nan)
    x, y = local_xy(lat, lon, origin_deg=origin_deg)
    counts = {
        "requested": int(times.size),
        "positioned": int(positioned.sum()),
        "outside_log": int((~inside).sum()),
        "in_gap": int((inside & ~positioned).sum()),
    }
    return Positions(
        time_s=times,
        lat_deg=lat,
        lon_deg=lon,
        x_m=x,
        y_m=y,
        origin_deg=origin_deg,
        max_gap_s=float(max_gap_s),
        counts=counts,
    )


def log_origin(log: GpsLog) -> tuple[float, float]:
    """(lat, lon) of the log's first fix: a common projection origin for traversals of one route."""
    return float(log.lat_deg[0]), float(log.lon_deg[0])


__all__ = [
    "GpsLog",
    "GpsLogWarning",
    "Positions",
    "WARNING_KINDS",
    "interpolate_positions",
    "local_xy",
    "log_origin",
    "parse_tid",
    "read_gps_log",
]
