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

from placebench.adapters import Matcher, Matches
from placebench.seqslam.difference import difference_matrix
from placebench.seqslam.preprocess import patch_normalise
from placebench.seqslam.search import SequenceParams, check_sequence_params
from placebench.sequence import run_sequence_search


@dataclass(frozen=True)
class SeqSLAMParams:
    """OpenSeqSLAM's parameters with their defaults, and the improvements (off by default)."""

    patch_size: int = 8
    """Side of the non-overlapping tiles of patch normalisation."""
    R: int = 10
    """Contrast window: database row i is normalised over rows i - R/2 .. i + R/2 (even, >= 0)."""
    ds: int = 10
    """Sequence length (ds + 1 query frames); an odd ds is rounded up to even, with a warning, as in the original."""
    vmin: float = 0.8
    """Slowest trajectory velocity, database frames per query frame."""
    vmax: float = 1.2
    """Fastest trajectory velocity; the velocities are (vmin*ds : vmax*ds) / ds."""
    Rwindow: int = 10
    """Window excluded around the best start for the uniqueness ratio (even, >= 0)."""
    contrast_enhancement: bool = True
    """Local contrast enhancement of the difference matrix (off: the paper's ablation)."""
    patch_normalisation: bool = True
    """Patch normalisation of the images (off: the paper's ablation; raw grey values are compared)."""
    flat_tiles_to_127: bool = False
    """Improvement: a tile of zero variance becomes 127 (the tile's mean level) instead of the original's 0."""
    velocity_corrected_match: bool = False
    """Improvement: report the frame the best trajectory visits at the query, s + floor(ds/2 v),
    instead of the original's s + ds/2, which is off by about one frame when v != 1."""

    def sequence(self) -> SequenceParams:
        """The parameters of the contrast enhancement and sequence search."""
        return SequenceParams(
            R=self.R,
            ds=self.ds,
            vmin=self.vmin,
            vmax=self.vmax,
            Rwindow=self.Rwindow,
            contrast_enhancement=self.contrast_enhancement,
            velocity_corrected_match=self.velocity_corrected_match,
        )


class SeqSLAM(Matcher):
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

    def preprocess(self, images: np.ndarray) -> np.ndarray:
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

    def difference_matrix(self, db: np.ndarray, query: np.ndarray) -> np.ndarray:
        """OpenSeqSLAM's difference matrix: SAD of the preprocessed images divided by the number
        of database images; float32 (n, m), rows database, columns query."""
        return difference_matrix(self.preprocess(db), self.preprocess(query), divisor=len(db))

    def match(self, db: np.ndarray, query: np.ndarray) -> Matches:
        if self.params.patch_size < 1:
            raise ValueError(f"patch_size must be a positive integer, got {self.params.patch_size!r}")
        check_sequence_params(self.params.sequence())
        return run_sequence_search(self.difference_matrix(db, query), self.params.sequence())
