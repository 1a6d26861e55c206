"""The sequence search after any single-image descriptor adapter's stages: ``seq(<adapter>)``.

The inner adapter describes and compares; its distance matrix (rows database, columns query) then
goes through OpenSeqSLAM's local contrast enhancement (unless switched off) and sequence search.
The matrix is enhanced in place, so no second n x m matrix is held.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from placebench.adapters import DescriptorAdapter, Matches, NearestSearch, SequenceSearch
from placebench.adapters.seqslam.contrast import enhance_contrast
from placebench.adapters.seqslam.search import SequenceParams, check_sequence_params, effective_ds, sequence_search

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


class SequenceMatcher(DescriptorAdapter):
    """``seq(<inner>)``: the inner adapter's fit, describe and compare, then OpenSeqSLAM's sequence search.

    Parameters
    ----------
    inner : a descriptor adapter with the nearest search (a single-image method).
    params : SequenceParams, OpenSeqSLAM's defaults when omitted; keyword overrides may follow.
    """

    Params = SequenceParams
    #: Class-level placeholders; each instance is named after its inner adapter, e.g. ``seq(sad)``.
    name = "seq"
    label = "sequence search"
    #: Not registered on its own: the registry builds it from ``seq(<variant>)``.
    variants: dict[str, dict[str, Any]] = {}

    def __init__(self, inner: DescriptorAdapter, params: SequenceParams | None = None, /, **overrides: Any) -> None:
        if not (isinstance(inner, DescriptorAdapter) and isinstance(inner.search, NearestSearch)):
            raise TypeError(f"seq(...) needs a single-image (descriptor) adapter, got {type(inner).__name__}")
        super().__init__(params, **overrides)
        self.inner = inner
        self.name = f"seq({inner.name})"
        self.label = f"seq({inner.label})"
        self.fits = inner.fits
        self.input = inner.input

    @property
    def search(self) -> SequenceSearch:
        return SequenceSearch(self.params)

    def check_parameters(self) -> None:
        self.inner.check_parameters()
        check_sequence_params(self.params)

    def cannot_match(self, width: int, height: int) -> str | None:
        return self.inner.cannot_match(width, height)

    def fit(self, training_images: np.ndarray) -> None:
        self.inner.fit(training_images)

    def fitted_model(self) -> dict[str, np.ndarray]:
        return self.inner.fitted_model()

    def load_model(self, model: dict[str, np.ndarray]) -> None:
        self.inner.load_model(model)

    def describe(self, images: np.ndarray) -> np.ndarray:
        return self.inner.describe(images)

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        return self.inner.compare(db_features, query_features, n_db=n_db)

    def parameters(self) -> dict[str, Any]:
        return {"inner": self.inner.name, "inner_params": self.inner.parameters(), **dataclasses.asdict(self.params)}
