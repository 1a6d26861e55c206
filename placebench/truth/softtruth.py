"""Hard and soft ground truth together: the hard set says which matches are correct; the soft
set, which holds it, widens it to the matches that are neither correct nor wrong
(docs/metrics.md, "Soft ground truth"; :func:`placebench.evaluation.metrics.outcomes` with ``soft=``).

Every rule has both tolerances: frame sync two frame tolerances, position two radii; the VPR
tutorial's ``GT.npz`` stores both sets (:mod:`placebench.data.readers.tutorial`), UTM-named sets take
two radii (:mod:`placebench.data.readers.utm`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placebench.truth.groundtruth import GroundTruth, by_frame_sync, by_position


@dataclass(frozen=True)
class HardSoft:
    """Hard ground truth and the soft one around it (soft holds every hard pair)."""

    hard: GroundTruth
    soft: GroundTruth

    def __post_init__(self) -> None:
        if (self.hard.n_db, self.hard.n_query) != (self.soft.n_db, self.soft.n_query):
            raise ValueError("hard and soft ground truth must be of the same database and queries")
        if not self.soft.is_correct(self.hard.query_pos, self.hard.db_pos).all():
            raise ValueError("the soft ground truth must hold every hard pair")


def _soft_not_below(hard: float, soft: float | None, name: str) -> float:
    soft = hard if soft is None else soft
    if soft < hard:
        raise ValueError(f"the soft {name} {soft} is smaller than the hard one {hard}")
    return soft


def frame_sync_hard_soft(db_frame_index: np.ndarray, query_frame_index: np.ndarray, *, tolerance_frames: int,
                         soft_tolerance_frames: int | None = None) -> HardSoft:
    """:func:`~placebench.truth.groundtruth.by_frame_sync` within ``tolerance_frames`` (hard) and within
    ``soft_tolerance_frames`` (soft; default: the same)."""
    soft = int(_soft_not_below(tolerance_frames, soft_tolerance_frames, "tolerance"))
    return HardSoft(by_frame_sync(db_frame_index, query_frame_index, tolerance_frames=tolerance_frames),
                    by_frame_sync(db_frame_index, query_frame_index, tolerance_frames=soft))


def position_hard_soft(db_xy: np.ndarray, query_xy: np.ndarray, *, radius_m: float,
                       soft_radius_m: float | None = None) -> HardSoft:
    """:func:`~placebench.truth.groundtruth.by_position` within ``radius_m`` (hard) and ``soft_radius_m``
    (soft; default: the same)."""
    soft = _soft_not_below(radius_m, soft_radius_m, "radius")
    return HardSoft(by_position(db_xy, query_xy, radius_m=radius_m), by_position(db_xy, query_xy, radius_m=soft))
