"""The adapter interface: how an algorithm under test plugs into placebench.

An adapter is a class with a name, a frozen dataclass of parameters and a table of named
parameter sets (variants). Each variant name is a stable output name: it becomes the
Snakemake wildcard and the file name of the adapter's results.

Two kinds exist:

- :class:`Matcher` turns a database and a query image set into one match per query.
- :class:`DistanceAdapter` (a single-image method) gives a distance between every database and
  every query image; its matches are the nearest database image, its score the distance.
  Any distance adapter can run under the sequence search as ``seq(<variant>)``.

Images are always grey ``uint8`` arrays of shape ``(N, H, W)``; adapters never modify them.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np


@dataclass(frozen=True)
class Matches:
    """One match per query.

    Attributes
    ----------
    matched_db_index : ndarray of int64, shape (m,)
        0-based database position matched to each query, ``-1`` where the adapter makes no match.
    score : ndarray of float64, shape (m,)
        Confidence of each match, **lower is more confident** (a distance or a uniqueness
        ratio); finite for every matched query, NaN where there is no match. Sweeping a
        threshold on it gives the precision-recall curve.
    ranking : ndarray of int64, shape (m, K), or None
        A single-image method's K best database positions per query, best first (its first
        column is ``matched_db_index``), for recall@N; None for a method that ranks nothing
        beyond its match (a sequence method).
    """

    matched_db_index: np.ndarray
    score: np.ndarray
    ranking: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.matched_db_index.shape != self.score.shape or self.score.ndim != 1:
            raise ValueError("matched_db_index and score must be 1-D arrays of equal length")
        unmatched = self.matched_db_index < 0
        if not np.all(np.isnan(self.score[unmatched])):
            raise ValueError("unmatched queries (index -1) must have a NaN score")
        bad = np.flatnonzero(~unmatched & ~np.isfinite(self.score))
        if bad.size:
            raise ValueError(f"matched queries must have a finite score; query {int(bad[0])} has "
                             f"{self.score[bad[0]]} ({bad.size} such queries)")
        if self.ranking is not None:
            ranking = np.asarray(self.ranking)
            if ranking.ndim != 2 or ranking.shape[0] != len(self.score) or ranking.shape[1] < 1:
                raise ValueError(f"ranking must have shape ({len(self.score)}, K), got {ranking.shape}")
            if not np.array_equal(ranking[:, 0], self.matched_db_index):
                raise ValueError("the ranking's first column must be the matched database index")

    def __len__(self) -> int:
        return len(self.score)


class Matcher(abc.ABC):
    """An algorithm that matches every query image to one database image (or to none)."""

    #: Registry name of the algorithm, e.g. ``"seqslam"``.
    name: ClassVar[str]
    #: A frozen dataclass holding every parameter with its default.
    Params: ClassVar[type]
    #: Named parameter sets: variant name -> overrides of ``Params``. The variant whose name is
    #: ``name`` must exist and use the defaults.
    variants: ClassVar[dict[str, dict[str, Any]]]
    #: Human-readable label for reports.
    label: ClassVar[str]
    #: The smallest images, (width, height) in pixels, the method can match. A view of a case with
    #: smaller images (a viewpoint-test crop) is not run for it, and the adapter is not ranked.
    min_size: ClassVar[tuple[int, int]] = (1, 1)

    def __init__(self, params: Any = None, /, **overrides: Any) -> None:
        base = params if params is not None else self.Params()
        if not isinstance(base, self.Params):
            raise TypeError(f"{type(self).__name__} expects {self.Params.__name__}, got {type(base).__name__}")
        self.params = dataclasses.replace(base, **overrides)

    @abc.abstractmethod
    def match(self, db: np.ndarray, query: np.ndarray) -> Matches:
        """Match each query image to the database.

        Parameters
        ----------
        db : ndarray of uint8, shape (n, H, W)
        query : ndarray of uint8, shape (m, H, W)

        Returns
        -------
        Matches with m entries.
        """

    def describe(self) -> dict[str, Any]:
        """Parameters as a plain dict, for provenance."""
        return dataclasses.asdict(self.params)

    def cannot_match(self, width: int, height: int) -> str | None:
        """Why the method cannot match images of ``width`` x ``height`` pixels; None if it can."""
        min_width, min_height = self.min_size
        if width < min_width or height < min_height:
            return (f"{self.label} needs images of at least {min_width}x{min_height} pixels, "
                    f"got {width}x{height}")
        return None


class DistanceAdapter(Matcher):
    """A single-image method: a distance between every database image and every query image."""

    @abc.abstractmethod
    def distance_matrix(self, db: np.ndarray, query: np.ndarray) -> np.ndarray:
        """Distances, lower is more similar.

        Parameters
        ----------
        db : ndarray of uint8, shape (n, H, W)
        query : ndarray of uint8, shape (m, H, W)

        Returns
        -------
        ndarray of float32, shape (n, m): rows are database images, columns query images.
        """

    def match(self, db: np.ndarray, query: np.ndarray) -> Matches:
        """The nearest database image of each query; the distance matrix is checked first
        (:func:`placebench.validation.check_distance_matrix`)."""
        from placebench.validation import check_distance_matrix

        distances = check_distance_matrix(self.distance_matrix(db, query), n_db=len(db), n_query=len(query))
        return nearest_matches(distances)


#: How many database positions a single-image method ranks per query (recall@1..20).
RANKING_DEPTH = 20


def nearest_matches(distances: np.ndarray, *, depth: int = RANKING_DEPTH) -> Matches:
    """Best database row per query column; the score is that distance (ties take the first row),
    with the ``depth`` best rows per query (fewer if the database is smaller) as the ranking.

    Parameters
    ----------
    distances : ndarray, shape (n, m), rows database, columns query.
    """
    if distances.shape[0] == 0:
        raise ValueError("no database images to match against")
    ranking = np.argsort(distances, axis=0, kind="stable")[:depth].T.astype(np.int64)
    best = ranking[:, 0].copy()
    score = distances[best, np.arange(distances.shape[1])].astype(np.float64)
    return Matches(matched_db_index=best, score=score, ranking=ranking)
