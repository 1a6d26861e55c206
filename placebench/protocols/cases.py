"""Evaluation cases on disk: the database frames, the query frames and their ground truth.

A case folder holds ``db.parquet`` and ``query.parquet`` (frame tables), ``gt.parquet``
(ground truth, positions relative to those two tables) and ``soft.parquet`` (the soft ground
truth, which holds the hard one; the hard one again where the benchmark has no soft tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from placebench.data.frametable import FrameTable, write_frame_table
from placebench.errors import InputError
from placebench.truth.groundtruth import GroundTruth, write_ground_truth


@dataclass(frozen=True)
class CaseData:
    """A case's frames and ground truth; ``soft`` (None: the same as ``gt``) holds every pair of ``gt``."""

    db: FrameTable
    query: FrameTable
    gt: GroundTruth
    soft: GroundTruth | None = None


def write_case(data: CaseData, *, db: str | Path, query: str | Path, gt: str | Path,
               soft: str | Path | None = None) -> None:
    """Write the case's files; ``soft`` is where its soft ground truth goes (``gt``'s pairs when it has none)."""
    write_frame_table(data.db, db)
    write_frame_table(data.query, query)
    write_ground_truth(data.gt, gt)
    if soft is not None:
        write_ground_truth(data.gt if data.soft is None else data.soft, soft)


def alternate_split_positions(n_frames: int, *, step: int, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the alternate-frame split of one traversal of ``n_frames`` frames.

    Database = frames ``k * step``, query = frames ``k * step + offset``, for every k where both exist.

    Returns
    -------
    (db_positions, query_positions), int64 arrays of equal length.
    """
    if not 0 < offset < step:
        raise ValueError(f"offset must lie strictly between 0 and the step ({step}), got {offset}")
    count = (n_frames - 1 - offset) // step + 1 if n_frames > offset else 0
    db = np.arange(count, dtype=np.int64) * step
    return db, db + offset


def frames_of_fraction(step: int, fraction: Fraction, *, source: str | Path) -> int:
    """``step * fraction`` as a whole number of frames, or an error naming ``source``."""
    offset = step * fraction
    if offset.denominator != 1:
        raise InputError(
            source, f"offset {fraction} of a {step}-frame step is {float(offset):g} frames, not a whole number"
        )
    return int(offset)
