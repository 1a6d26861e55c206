"""Precomputed matches: one match per query computed elsewhere, read from
``<folder>/<db digest>-<query digest>.csv`` (:mod:`placebench.adapters.descriptors`), so that any protocol
and every view of the viewpoint test scores them.

The folder is the parameter ``folder``; left empty, the environment variable ``PLACEBENCH_MATCHES``,
else ``matches`` in the working directory.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from placebench.adapters import Matcher, Matches
from placebench.adapters.descriptors import matches_path, read_matches_csv


@dataclass(frozen=True)
class PrecomputedMatchesParams:
    folder: str = ""
    """Folder of ``<db digest>-<query digest>.csv`` files; empty: $PLACEBENCH_MATCHES or ./matches."""


class PrecomputedMatches(Matcher):
    name = "precomputed-matches"
    label = "Precomputed matches"
    Params = PrecomputedMatchesParams
    variants = {"precomputed-matches": {}}

    def folder(self) -> str:
        return self.params.folder or os.environ.get("PLACEBENCH_MATCHES", "") or "matches"

    def parameters(self) -> dict[str, Any]:
        return {"folder": self.folder()}

    def match(self, db: np.ndarray, query: np.ndarray) -> Matches:
        return read_matches_csv(matches_path(self.folder(), db, query), n_db=len(db), n_query=len(query))
