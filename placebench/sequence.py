"""The sequence search as a matcher around any single-image (distance) adapter: ``seq(<adapter>)``.

The inner adapter's distance matrix (rows database, columns query) goes through OpenSeqSLAM's
local contrast enhancement (unless switched off) and sequence search. The matrix returned by
the inner adapter is enhanced in place, so no second n x m matrix is held.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from placebench.adapters import DistanceAdapter, Matcher, Matches
from placebench.seqslam.contrast import enhance_contrast
from placebench.seqslam.search import SequenceParams, check_sequence_params, effective_ds, sequence_search

__all__ = ["SequenceMatcher", "SequenceParams", "run_sequence_search"]


def run_sequence_search(distances: np.ndarray, params: SequenceParams) -> Matches:
    """Contrast enhancement (if enabled, in place when ``distances`` is float32 with contiguous
    rows) and sequence search.

    Parameters
    ----------
    distances : ndarray, shape (n, m), rows database, columns query; lower is more similar.

    Returns
    -------
    Matches with m entries; score is the uniqueness ratio.
    """
    check_sequence_params(params)
    ds = effective_ds(params.ds)
    d = np.ascontiguousarray(distances, dtype=np.float32)
    if params.contrast_enhancement:
        enhance_contrast(d, R=params.R, out=d)
    return sequence_search(
        d,
        ds=ds,
        vmin=params.vmin,
        vmax=params.vmax,
        Rwindow=params.Rwindow,
        velocity_corrected=params.velocity_corrected_match,
    )


class SequenceMatcher(Matcher):
    """``seq(<inner>)``: OpenSeqSLAM's sequence search over the inner adapter's distances.

    Parameters
    ----------
    inner : the single-image adapter whose ``distance_matrix`` is searched.
    params : SequenceParams, OpenSeqSLAM's defaults when omitted; keyword overrides may follow.
    """

    Params = SequenceParams
    #: Class-level placeholders; each instance is named after its inner adapter, e.g. ``seq(sad)``.
    name = "seq"
    label = "sequence search"
    #: Not registered on its own: the registry builds it from ``seq(<variant>)``.
    variants: dict[str, dict[str, Any]] = {}

    def __init__(self, inner: DistanceAdapter, params: SequenceParams | None = None, /, **overrides: Any) -> None:
        if not isinstance(inner, DistanceAdapter):
            raise TypeError(f"seq(...) needs a single-image (distance) adapter, got {type(inner).__name__}")
        super().__init__(params, **overrides)
        self.inner = inner
        self.name = f"seq({inner.name})"
        self.label = f"seq({inner.label})"

    def cannot_match(self, width: int, height: int) -> str | None:
        return self.inner.cannot_match(width, height)

    def match(self, db: np.ndarray, query: np.ndarray) -> Matches:
        from placebench.validation import check_distance_matrix

        check_sequence_params(self.params)
        distances = check_distance_matrix(self.inner.distance_matrix(db, query), n_db=len(db), n_query=len(query))
        return run_sequence_search(distances, self.params)

    def describe(self) -> dict[str, Any]:
        return {"inner": self.inner.name, "inner_params": self.inner.describe(), **dataclasses.asdict(self.params)}
