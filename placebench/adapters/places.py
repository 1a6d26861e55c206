"""Which training frames show the same place: what a fit stage that learns from weak supervision
(:attr:`~placebench.adapters.DescriptorAdapter.fit_needs_places`) is given beside the training images.

The ground truth of the benchmark gives the places (:meth:`placebench.truth.GroundTruthKind.training_places`):
GPS positions as planar metres, positives within the truth's radius and negatives beyond
:data:`NEGATIVE_BEYOND_M` (NetVLAD's 10 m and 25 m, Arandjelović et al. 2016); frame-synchronised
recordings as the source frame number along the route, positives within the truth's frame tolerance
and negatives beyond :data:`NEGATIVE_RATIO` times it. A frame's potential positives are the other
frames within ``positive_within`` of it; its negatives are the frames farther than
``negative_beyond``; frames in between are neither, and a frame of unknown place (NaN) is none of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Negatives are at least this far (metres) from a query: NetVLAD's 25 m.
NEGATIVE_BEYOND_M = 25.0
#: Where places are frame numbers, negatives are beyond this multiple of the positives' tolerance
#: (NetVLAD's 25 m over its 10 m).
NEGATIVE_RATIO = 2.5


@dataclass(frozen=True)
class TrainingPlaces:
    """The places of the N training frames, in the order the fit stage gets the images.

    Attributes
    ----------
    coordinates : ndarray of float64, shape (N, D)
        Each frame's place (planar metres east and north, D = 2; or the source frame number, D = 1);
        a row with a NaN is a frame of unknown place. Stored as a read-only copy.
    positive_within : float
        Frames within this distance (inclusive, in the coordinates' unit) of a frame show its place.
    negative_beyond : float
        Frames farther than this (at least ``positive_within``) show another place.
    unit : str
        The coordinates' unit, ``"m"`` or ``"frames"``, for provenance.
    """

    coordinates: np.ndarray
    positive_within: float
    negative_beyond: float
    unit: str

    def __post_init__(self) -> None:
        coordinates = np.array(self.coordinates, dtype=np.float64)
        if coordinates.ndim != 2 or coordinates.shape[1] < 1:
            raise ValueError(f"coordinates must be an array (N, D), got shape {coordinates.shape}")
        if not (0 <= self.positive_within <= self.negative_beyond):
            raise ValueError(f"need 0 <= positive_within <= negative_beyond, got {self.positive_within} and "
                             f"{self.negative_beyond}")
        coordinates.flags.writeable = False
        object.__setattr__(self, "coordinates", coordinates)
        object.__setattr__(self, "positive_within", float(self.positive_within))
        object.__setattr__(self, "negative_beyond", float(self.negative_beyond))

    def __len__(self) -> int:
        return len(self.coordinates)

    def distances(self) -> np.ndarray:
        """Euclidean distances between the frames' places, float64 (N, N); NaN where one is unknown."""
        differences = self.coordinates[:, None, :] - self.coordinates[None, :, :]
        return np.sqrt(np.einsum("ijk,ijk->ij", differences, differences))

    def triplets(self) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
        """(queries, potential positives, negatives): the frames (int64, increasing) that have at
        least one potential positive and one negative, and for each of them, those frames' indices
        (int64 arrays, increasing)."""
        distances = self.distances()
        known = np.isfinite(distances)
        positive = known & (distances <= self.positive_within)
        np.fill_diagonal(positive, False)
        negative = known & (distances > self.negative_beyond)
        queries = np.flatnonzero(positive.any(axis=1) & negative.any(axis=1))
        return (queries, [np.flatnonzero(positive[q]) for q in queries],
                [np.flatnonzero(negative[q]) for q in queries])

    def provenance(self) -> dict:
        """What model.json records of the places: unit, thresholds, frames and triplets."""
        queries = self.triplets()[0]
        return {"unit": self.unit, "positive_within": self.positive_within, "negative_beyond": self.negative_beyond,
                "n_frames": len(self), "n_placed": int(np.isfinite(self.coordinates).all(axis=1).sum()),
                "triplets": int(len(queries))}
