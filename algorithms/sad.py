"""SAD: the single-image baseline of the sequence-matching literature.

Each image is patch-normalised (8x8 tiles, as in SeqSLAM) and compared with every other by the
sum of absolute differences; the best match of a query is the database image with the lowest
sum, and that sum is the score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placebench.adapters import DistanceAdapter
from placebench.seqslam import patch_normalise, sad_matrix


@dataclass(frozen=True)
class SADParams:
    patch_size: int = 8
    """Side of the square tiles for patch normalisation (0 turns normalisation off)."""
    flat_tiles_to_127: bool = False
    """Map tiles of zero variance to 127 instead of the original's 0."""


class SAD(DistanceAdapter):
    name = "sad"
    label = "SAD"
    Params = SADParams
    variants = {"sad": {}}

    def distance_matrix(self, db: np.ndarray, query: np.ndarray) -> np.ndarray:
        pixels = np.float32(db.shape[1] * db.shape[2])
        distances = sad_matrix(self._prepare(db), self._prepare(query))
        return np.divide(distances, pixels, out=distances)

    def _prepare(self, images: np.ndarray) -> np.ndarray:
        if self.params.patch_size == 0:
            return images
        return patch_normalise(images, patch_size=self.params.patch_size, flat_to_127=self.params.flat_tiles_to_127)
