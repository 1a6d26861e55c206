"""UTM-named images, as the deep geo-localisation benchmarks store them: ``database/`` and
``queries/`` folders of images named ``@UTM_east@UTM_north@UTM_zone_number@UTM_zone_letter@...@.jpg``
(the fields after the fourth are free). Positives lie within 25 m by default.

Images are taken in file-name order. Every image of a set must name the same UTM zone: distances
across zones are not Euclidean in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from placebench.data.images import image_files
from placebench.errors import InputError
from placebench.truth.groundtruth import GroundTruth
from placebench.truth.softtruth import HardSoft, position_hard_soft

#: Positives of the deep geo-localisation benchmarks: within this many metres.
RADIUS_M = 25.0


@dataclass(frozen=True)
class UtmSet:
    """A UTM-named image set.

    Attributes
    ----------
    db_files, query_files : the images of ``database/`` and ``queries/``, in file-name order.
    db_xy, query_xy : float64 (n, 2), UTM (east, north) metres of each image.
    zone : the UTM zone, e.g. ``"10S"``.
    truth : :class:`~placebench.truth.softtruth.HardSoft`, within ``radius_m`` and within
        ``soft_radius_m`` (the same when no soft radius is given).
    """

    db_files: tuple[Path, ...]
    query_files: tuple[Path, ...]
    db_xy: np.ndarray
    query_xy: np.ndarray
    zone: str
    truth: HardSoft

    @property
    def hard(self) -> GroundTruth:
        return self.truth.hard

    @property
    def soft(self) -> GroundTruth:
        return self.truth.soft


def utm_of_name(path: str | Path) -> tuple[float, float, str]:
    """(east, north, zone) from an image name ``@east@north@zone_number@zone_letter@...``."""
    path = Path(path)
    fields = path.name.split("@")
    if len(fields) < 5 or fields[0] != "":
        raise InputError(path, "name is not @UTM_east@UTM_north@UTM_zone_number@UTM_zone_letter@...")
    try:
        east, north = float(fields[1]), float(fields[2])
    except ValueError as exc:
        raise InputError(path, f"UTM east/north {fields[1]!r}, {fields[2]!r} are not numbers") from exc
    if not (np.isfinite(east) and np.isfinite(north)):
        raise InputError(path, "UTM east/north must be finite numbers")
    return east, north, f"{fields[3]}{fields[4]}"


def _folder(folder: Path, order: str = "name") -> tuple[list[Path], np.ndarray, set[str]]:
    files = image_files(folder, order=order)
    parsed = [utm_of_name(f) for f in files]
    return files, np.array([(e, n) for e, n, _ in parsed], dtype=np.float64), {z for _, _, z in parsed}


def utm_positions(folder: str | Path, *, order: str = "name") -> tuple[np.ndarray, str]:
    """UTM (east, north) metres, float64 (n, 2), of the images of ``folder`` in ``order`` (that of
    :func:`~placebench.data.images.image_files`), and their one UTM zone."""
    folder = Path(folder)
    _, xy, zones = _folder(folder, order)
    if len(zones) != 1:
        raise InputError(folder, f"images name several UTM zones ({', '.join(sorted(zones))}); use one zone")
    return xy, zones.pop()


def read_utm_set(root: str | Path, *, radius_m: float = RADIUS_M, soft_radius_m: float | None = None) -> UtmSet:
    """Read ``root/database`` and ``root/queries``; positives within ``radius_m`` metres (inclusive)
    and, for the soft set, within ``soft_radius_m`` (at least ``radius_m``; default: ``radius_m``)."""
    root = Path(root)
    db_files, db_xy, db_zones = _folder(root / "database")
    query_files, query_xy, query_zones = _folder(root / "queries")
    zones = db_zones | query_zones
    if len(zones) != 1:
        raise InputError(root, f"images name several UTM zones ({', '.join(sorted(zones))}); use one zone")
    return UtmSet(tuple(db_files), tuple(query_files), db_xy, query_xy, zones.pop(),
                  position_hard_soft(db_xy, query_xy, radius_m=radius_m, soft_radius_m=soft_radius_m))
