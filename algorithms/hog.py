"""HOG: histograms of oriented gradients (OpenCV's HOGDescriptor) on the grey thumbnail.

The whole thumbnail is one detection window: 8x8-pixel cells, 16x16 blocks moved by 8 pixels,
9 unsigned orientation bins, L2-Hys block normalisation. Images are compared by the Euclidean
distance between their descriptors. Gradient histograms tolerate small shifts better than raw
pixel differences, which is what the viewpoint test probes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.distance import cdist

from placebench.adapters import DistanceAdapter


@dataclass(frozen=True)
class HOGParams:
    cell_size: int = 8
    """Side of a cell in pixels."""
    block_cells: int = 2
    """Side of a block in cells; blocks move by one cell."""
    bins: int = 9
    """Orientation bins over 0..180 degrees."""


class HOG(DistanceAdapter):
    name = "hog"
    label = "HOG"
    Params = HOGParams
    variants = {"hog": {}}

    def descriptors(self, images: np.ndarray) -> np.ndarray:
        """HOG descriptors.

        Parameters
        ----------
        images : ndarray of uint8, shape (N, H, W); H and W must hold whole blocks.

        Returns
        -------
        ndarray of float32, shape (N, D).
        """
        p = self.params
        height, width = images.shape[1:]
        cell, block = p.cell_size, p.cell_size * p.block_cells
        if (width - block) % cell or (height - block) % cell or width < block or height < block:
            raise ValueError(f"a {width}x{height} image does not hold whole {block}x{block} blocks moved by {cell}")
        hog = cv2.HOGDescriptor((width, height), (block, block), (cell, cell), (cell, cell), p.bins)
        return np.stack([hog.compute(np.ascontiguousarray(image)).ravel() for image in images]).astype(np.float32)

    def distance_matrix(self, db: np.ndarray, query: np.ndarray) -> np.ndarray:
        return cdist(self.descriptors(db), self.descriptors(query), metric="euclidean").astype(np.float32)
