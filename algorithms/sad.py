"""SAD: the single-image baseline of the sequence-matching literature.

Each image is patch-normalised (8x8 tiles, as in SeqSLAM) and compared with every other by the
sum of absolute differences; the best match of a query is the database image with the lowest
sum, and that sum is the score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placebench.adapters import DescriptorAdapter
from placebench.adapters.seqslam import patch_normalise, sad_matrix


@dataclass(frozen=True)
class SADParams:
    patch_size: int = 8
    """Side of the square tiles for patch normalisation (0 turns normalisation off)."""
    flat_tiles_to_127: bool = False
    """Map tiles of zero variance to 127 instead of the original's 0."""


class SAD(DescriptorAdapter):
    """Stages: patch normalisation, SAD per pixel, nearest match."""

    name = "sad"
    label = "SAD"
    Params = SADParams
    variants = {"sad": {}}

    def describe(self, images: np.ndarray) -> np.ndarray:
        """Patch-normalised images (unchanged when ``patch_size`` is 0), uint8 (N, H, W)."""
        if self.params.patch_size == 0:
            return images
        return patch_normalise(images, patch_size=self.params.patch_size, flat_to_127=self.params.flat_tiles_to_127)

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        """Sums of absolute differences divided by the pixels of an image, float32 (b, q)."""
        pixels = np.float32(db_features.shape[1] * db_features.shape[2])
        distances = sad_matrix(db_features, query_features)
        return np.divide(distances, pixels, out=distances)
