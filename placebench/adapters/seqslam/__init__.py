"""SeqSLAM as the original 2013 OpenSeqSLAM computes it, with fast compiled kernels.

Stages, each usable on its own and by blocks (for tiling the quadratic work):

- :func:`patch_normalise` (and :func:`rgb_to_grey`, :func:`crop`): per-image preprocessing.
- :func:`difference_matrix` / :func:`sad_matrix`: exact sums of absolute differences.
- :func:`enhance_contrast` (whole, in place) or :func:`enhance_rows` + :func:`combine_minima`
  + :func:`subtract_minimum` (by blocks of database rows with a halo).
- :func:`sequence_search` (whole) or :func:`search_block` (by blocks of query columns with a halo).

:func:`kernel_path` tells which instruction-set path runs (``PLACEBENCH_KERNEL`` forces one).
:mod:`placebench.adapters.seqslam.reference` is a plain-numpy implementation of the specification.
"""

from placebench.adapters.seqslam.contrast import combine_minima, enhance_contrast, enhance_rows, subtract_minimum
from placebench.adapters.seqslam.difference import difference_matrix, sad_matrix
from placebench.adapters.seqslam.kernels import available_kernels, kernel_path, thread_count
from placebench.adapters.seqslam.preprocess import crop, patch_normalise, rgb_to_grey
from placebench.adapters.seqslam.search import (
    SequenceParams,
    check_sequence_params,
    effective_ds,
    search_block,
    sequence_search,
    velocity_offsets,
)

__all__ = [
    "SequenceParams",
    "available_kernels",
    "combine_minima",
    "crop",
    "difference_matrix",
    "check_sequence_params",
    "effective_ds",
    "enhance_contrast",
    "enhance_rows",
    "kernel_path",
    "patch_normalise",
    "rgb_to_grey",
    "sad_matrix",
    "search_block",
    "sequence_search",
    "subtract_minimum",
    "thread_count",
    "velocity_offsets",
]
