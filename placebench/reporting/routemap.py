"""A route map: GPS logs of several traversals overlaid, with a table of each log's defects."""

from __future__ import annotations

import warnings
from pathlib import Path

from placebench.reporting.figures import plt
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from placebench.atomic import atomic_path  # noqa: E402
from placebench.data.gps import GpsLogWarning, read_gps_log  # noqa: E402


def _breaks(time_s: np.ndarray, *, gap_s: float) -> np.ndarray:
    """Indices after which a drawn track is interrupted (gaps longer than ``gap_s``)."""
    return np.flatnonzero(np.diff(time_s) > gap_s) + 1


def route_map(logs: dict[str, str | Path], *, out_figure: str | Path, title: str, gap_s: float = 60.0) -> pd.DataFrame:
    """Draw every log's track (longitude against latitude) and return one row of counts per log.

    Tracks are not joined across gaps longer than ``gap_s`` seconds, so no position is drawn that
    the log does not hold. Later tracks are drawn thinner, so that tracks of the same route stay
    visible on top of each other.
    """
    rows = []
    fig, ax = plt.subplots(figsize=(5.5, 6.5))
    widths = np.linspace(4.0, 1.0, num=len(logs)) if len(logs) > 1 else [1.5]
    for width, (name, path) in zip(widths, logs.items()):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GpsLogWarning)
            log = read_gps_log(path)
        pieces = np.split(np.arange(len(log)), _breaks(log.time_s, gap_s=gap_s))
        colour = None
        for piece in pieces:
            line, = ax.plot(log.lon_deg[piece], log.lat_deg[piece], lw=width, color=colour,
                            label=name if colour is None else None)
            colour = line.get_color()
        rows.append({"traversal": name, "rows": log.n_rows, "kept": len(log),
                     "longest_gap_s": log.max_gap_s, **log.counts})
    ax.set(xlabel="longitude (degrees east)", ylabel="latitude (degrees north)", title=title)
    ax.set_aspect(1 / np.cos(np.radians(np.nanmean(ax.get_ylim()))))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(out_figure) as tmp:
        fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
    return pd.DataFrame(rows)
