"""SeqSLAM as the original 2013 OpenSeqSLAM release computes it (Sünderhauf, Neubert, Protzel).

Images (grey uint8, 64x32 in the original) are patch-normalised, compared by the sum of absolute
differences divided by the number of database images, contrast-enhanced over windows of
database rows, and matched by searching straight-line trajectories over ds + 1 query frames.
The default variant ``seqslam`` reproduces the original, quirks included; the improvements the
specification lists are separate switches, off by default. See docs/seqslam.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placebench.adapters import DescriptorAdapter, SequenceSearch
from placebench.adapters.seqslam.difference import difference_matrix
from placebench.adapters.seqslam.preprocess import patch_normalise
from placebench.adapters.seqslam.search import SequenceParams


@dataclass(frozen=True)
class SeqSLAMParams(SequenceParams):
    """OpenSeqSLAM's parameters with their defaults, and the improvements (off by default): the
    contrast-enhancement and sequence-search parameters of :class:`SequenceParams`, and these."""

    patch_size: int = 8
    """Side of the non-overlapping tiles of patch normalisation."""
    patch_normalisation: bool = True
    """Patch normalisation of the images (off: the paper's ablation; raw grey values are compared)."""
    flat_tiles_to_127: bool = False
    """Improvement: a tile of zero variance becomes 127 (the tile's mean level) instead of the original's 0."""

    def check(self) -> None:
        super().check()
        if isinstance(self.patch_size, bool) or not isinstance(self.patch_size, (int, np.integer)) or self.patch_size < 1:
            raise ValueError(f"patch_size must be a positive integer, got {self.patch_size!r}")


class SeqSLAM(DescriptorAdapter):
    """Stages: patch normalisation, SAD / number of database images, sequence search."""

    name = "seqslam"
    label = "SeqSLAM"
    Params = SeqSLAMParams
    variants = {
        "seqslam": {},
        "seqslam-no-contrast": {"contrast_enhancement": False},
        "seqslam-no-patchnorm": {"patch_normalisation": False},
        "seqslam-ds2": {"ds": 2},
        "seqslam-ds5": {"ds": 5},
        "seqslam-ds20": {"ds": 20},
        "seqslam-ds30": {"ds": 30},
        "seqslam-ds40": {"ds": 40},
        "seqslam-flat127": {"flat_tiles_to_127": True},
        "seqslam-velcorr": {"velocity_corrected_match": True},
    }

    @property
    def search(self) -> SequenceSearch:
        return SequenceSearch(self.params.sequence())

    def check_parameters(self) -> None:
        self.params.check()

    def describe(self, images: np.ndarray) -> np.ndarray:
        """Patch-normalised images (or the images unchanged when normalisation is off).

        Parameters
        ----------
        images : ndarray of uint8, shape (N, H, W)

        Returns
        -------
        ndarray of uint8, shape (N, H, W)
        """
        if not self.params.patch_normalisation:
            return images
        return patch_normalise(images, patch_size=self.params.patch_size, flat_to_127=self.params.flat_tiles_to_127)

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        """OpenSeqSLAM's difference matrix: SAD of the described images divided by the number
        of database images of the whole case; float32 (b, q), rows database, columns query."""
        return difference_matrix(db_features, query_features, divisor=n_db)
