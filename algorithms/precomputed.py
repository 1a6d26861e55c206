"""Precomputed: descriptors computed elsewhere (:mod:`placebench.adapters.descriptors`), compared by
Euclidean distance like any descriptor method, and searchable as ``seq(precomputed)``.

The folder of descriptor files is the parameter ``folder``; left empty, it is the environment
variable ``PLACEBENCH_DESCRIPTORS``, else ``descriptors`` in the working directory.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from placebench.adapters import DistanceAdapter
from placebench.adapters.descriptors import read_descriptors
from placebench.errors import InputError


@dataclass(frozen=True)
class PrecomputedParams:
    folder: str = ""
    """Folder of ``<image-set digest>.npy`` files and their ``.images.csv`` indexes; empty:
    $PLACEBENCH_DESCRIPTORS or ./descriptors."""


class Precomputed(DistanceAdapter):
    name = "precomputed"
    label = "Precomputed descriptors"
    Params = PrecomputedParams
    variants = {"precomputed": {}}

    def folder(self) -> str:
        return self.params.folder or os.environ.get("PLACEBENCH_DESCRIPTORS", "") or "descriptors"

    def parameters(self) -> dict[str, Any]:
        return {"folder": self.folder()}

    def distance_matrix(self, db: np.ndarray, query: np.ndarray) -> np.ndarray:
        from scipy.spatial.distance import cdist  # imported here: the registry imports this module

        db_d, query_d = read_descriptors(self.folder(), db), read_descriptors(self.folder(), query)
        if db_d.shape[1] != query_d.shape[1]:
            raise InputError(self.folder(), f"query descriptors have {query_d.shape[1]} dimensions, "
                                            f"the database's {db_d.shape[1]}")
        return cdist(db_d, query_d, metric="euclidean").astype(np.float32)
