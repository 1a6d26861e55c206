"""HOG: histograms of oriented gradients (OpenCV's HOGDescriptor) on the grey thumbnail.

The whole thumbnail is one detection window: 8x8-pixel cells, 16x16 blocks moved by 8 pixels,
9 unsigned orientation bins, L2-Hys block normalisation. Images are compared by the Euclidean
distance between their descriptors. An image whose sides do not hold whole blocks (a 38-column
crop of the offset40 view) is first resized, with OpenCV's area interpolation, to the nearest size
that does. Gradient histograms tolerate small shifts better than raw
pixel differences, which is what the viewpoint test probes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from placebench.adapters import DescriptorAdapter


@dataclass(frozen=True)
class HOGParams:
    cell_size: int = 8
    """Side of a cell in pixels."""
    block_cells: int = 2
    """Side of a block in cells; blocks move by one cell."""
    bins: int = 9
    """Orientation bins over 0..180 degrees."""


def _whole_blocks(side: int, block: int, cell: int) -> int:
    """The size nearest to ``side`` that holds whole blocks moved by one cell."""
    return block + cell * int(round((side - block) / cell))


class HOG(DescriptorAdapter):
    name = "hog"
    label = "HOG"
    Params = HOGParams
    variants = {"hog": {}}

    def describe(self, images: np.ndarray) -> np.ndarray:
        """HOG descriptors.

        Parameters
        ----------
        images : ndarray of uint8, shape (N, H, W) with H and W at least one block.

        Returns
        -------
        ndarray of float32, shape (N, D).
        """
        p = self.params
        cell, block = p.cell_size, p.cell_size * p.block_cells
        height, width = images.shape[1:]
        if width < block or height < block:
            raise ValueError(f"a {width}x{height} image is smaller than one {block}x{block} block")
        fitted = (_whole_blocks(width, block, cell), _whole_blocks(height, block, cell))
        hog = cv2.HOGDescriptor(fitted, (block, block), (cell, cell), (cell, cell), p.bins)
        rows = []
        for image in images:
            if fitted != (width, height):
                image = cv2.resize(image, fitted, interpolation=cv2.INTER_AREA)
            rows.append(hog.compute(np.ascontiguousarray(image)).ravel())
        return np.stack(rows).astype(np.float32)

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        """Euclidean distances between descriptors, float32 (b, q)."""
        from scipy.spatial.distance import cdist  # imported here: the registry imports this module

        return cdist(db_features, query_features, metric="euclidean").astype(np.float32)
