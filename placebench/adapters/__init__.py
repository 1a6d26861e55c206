"""The adapter interface: how an algorithm under test plugs into placebench.

An adapter is a class with a name, a frozen dataclass of parameters and a table of named
parameter sets (variants). Each variant name is a stable output name: it becomes the
Snakemake wildcard and the file name of the adapter's results.

Two kinds exist:

- :class:`Matcher` turns a database and a query image set into one match per query, as a whole
  (``match(db, query)``): for methods that fit none of the stages below.
- :class:`DescriptorAdapter` declares its stages, which placebench runs (and tiles) itself:

  - *fit* (optional, :attr:`~DescriptorAdapter.fits`): learn from training images first (the
    benchmark definition's ``training`` traversals, never a traversal a case queries); the fit
    job saves what was learned (:meth:`~DescriptorAdapter.fitted_model`) and every describe job
    loads it (:meth:`~DescriptorAdapter.load_model`). An adapter that declares
    :attr:`~DescriptorAdapter.fit_needs_places` is also told which training frames show the same
    place (:class:`~placebench.adapters.places.TrainingPlaces`, from the benchmark's ground truth);
  - *describe*: images -> features, one row per image, each row depending on its image alone
    (computed once per traversal, frame rate and column window, and cached);
  - *compare*: a block of database features against a block of query features -> distances;
  - *search*: :class:`NearestSearch` (the nearest database image of each query) or
    :class:`SequenceSearch` (OpenSeqSLAM's contrast enhancement and sequence search).

  :class:`DistanceAdapter` is a descriptor adapter whose features are the images themselves and
  whose compare is its ``distance_matrix``. Any descriptor adapter with the nearest search runs
  under the sequence search as ``seq(<variant>)``.

Images are grey ``uint8`` arrays of shape ``(N, H, W)`` at the benchmark's frame size, unless
the adapter declares another :class:`Input` (a size, colour: ``(N, H, W, 3)`` RGB), for which the
frames are extracted once per traversal; adapters never modify them.
"""

from __future__ import annotations

import abc
import dataclasses
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from placebench.adapters.places import TrainingPlaces
    from placebench.adapters.seqslam.search import SequenceParams


@dataclass(frozen=True)
class Input:
    """The images an adapter describes, in grey or in colour (RGB, a last axis of 3): ``width`` x
    ``height`` pixels, or the benchmark's frame size (neither given, the default), or, with
    ``source_widths = (min, max)``, each traversal's own source resolution (the video's or the image
    folder's) scaled, keeping its aspect ratio, to a width within ``min .. max`` (larger sources
    are scaled down, smaller ones up: a thumbnail dataset is upsampled, and its frame tables say so)."""

    width: int | None = None
    height: int | None = None
    colour: bool = False
    source_widths: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if (self.width is None) != (self.height is None) or any(
                v is not None and (not isinstance(v, int) or v < 1) for v in (self.width, self.height)):
            raise ValueError(f"an input gives both width and height as positive integers, or neither: {self}")
        if self.source_widths is not None:
            low, high = self.source_widths
            if self.width is not None or not (isinstance(low, int) and isinstance(high, int) and 1 <= low <= high):
                raise ValueError(f"source_widths is (min, max) with 1 <= min <= max, without width and height: {self}")

    def size(self, frames: tuple[int, int]) -> tuple[int, int]:
        """(width, height) of this input for a benchmark whose frames are ``frames`` (width, height);
        for a source-resolution input, the smallest it can be, at the frames' aspect ratio (the
        source's own aspect is known only from its files: :meth:`source_size`)."""
        if self.source_widths is not None:
            low = self.source_widths[0]
            return low, max(1, int(round(low * frames[1] / max(frames[0], 1))))
        return (self.width, self.height) if self.width is not None else tuple(frames)

    def source_size(self, source: tuple[int, int]) -> tuple[int, int]:
        """(width, height) of a source-resolution input for a source of ``source`` (width, height):
        the width clamped to ``source_widths``, the height by the source's aspect ratio (rounded)."""
        low, high = self.source_widths
        width = min(max(source[0], low), high)
        return width, max(1, int(round(source[1] * width / source[0])))

    def name(self, frames: tuple[int, int]) -> str | None:
        """The input's file-name token (``128x64-rgb``, ``src320-640-grey``), None where it is the
        benchmark's own frames."""
        tone = "rgb" if self.colour else "grey"
        if self.source_widths is not None:
            return f"src{self.source_widths[0]}-{self.source_widths[1]}-{tone}"
        width, height = self.size(frames)
        if (width, height) == tuple(frames) and not self.colour:
            return None
        return f"{width}x{height}-{tone}"

    @classmethod
    def from_name(cls, name: str) -> "Input":
        """Inverse of :meth:`name`; ``ValueError`` for a name that is not ``<W>x<H>-rgb|grey`` or
        ``src<min>-<max>-rgb|grey``."""
        found = re.fullmatch(r"(\d+)x(\d+)-(rgb|grey)", name)
        if found:
            return cls(int(found[1]), int(found[2]), found[3] == "rgb")
        found = re.fullmatch(r"src(\d+)-(\d+)-(rgb|grey)", name)
        if found and int(found[1]) <= int(found[2]):
            return cls(colour=found[3] == "rgb", source_widths=(int(found[1]), int(found[2])))
        raise ValueError(f"not an input name: {name!r} (expected <width>x<height>-rgb|grey or src<min>-<max>-rgb|grey)")


#: The benchmark's frames, grey: what every adapter sees unless it declares otherwise.
DEFAULT_INPUT = Input()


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
    #: The images the adapter describes (its describe stage; a matcher's ``match`` always gets the
    #: benchmark's grey frames).
    input: ClassVar[Input] = DEFAULT_INPUT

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

    def parameters(self) -> dict[str, Any]:
        """Parameters as a plain dict, for provenance."""
        return dataclasses.asdict(self.params)

    def check_parameters(self) -> None:
        """Raise ``ValueError`` naming the first invalid parameter, before any image is read."""

    def cannot_match(self, width: int, height: int) -> str | None:
        """Why the method cannot match images of ``width`` x ``height`` pixels; None if it can."""
        min_width, min_height = self.min_size
        if width < min_width or height < min_height:
            return (f"{self.label} needs images of at least {min_width}x{min_height} pixels, "
                    f"got {width}x{height}")
        return None


@dataclass(frozen=True)
class NearestSearch:
    """The search of a single-image method: the nearest database image of each query, whose
    distance is the score, with the :data:`RANKING_DEPTH` nearest as the ranking."""


@dataclass(frozen=True)
class SequenceSearch:
    """OpenSeqSLAM's local contrast enhancement and sequence search over the distances."""

    params: SequenceParams


class DescriptorAdapter(Matcher):
    """An adapter made of stages that placebench runs: fit (optional), describe, compare, search.

    placebench describes each image set once (for every view, and shares the features between
    ``hog`` and ``seq(hog)``), then compares blocks of features (tiles) and searches the
    distances. ``match`` is defined by the stages and cannot be overridden: a method that matches
    otherwise is a :class:`Matcher`.
    """

    #: True if :meth:`fit` must run on training images before :meth:`describe`.
    fits: ClassVar[bool] = False
    #: True if :meth:`fit` also needs to know which training frames show the same place (weak
    #: supervision from the ground truth of the training data): it is then called as
    #: ``fit(training_images, places=TrainingPlaces)``; otherwise as ``fit(training_images)``.
    fit_needs_places: ClassVar[bool] = False
    #: The search over the distances; a subclass whose search depends on its parameters defines
    #: it as a property.
    search: ClassVar[NearestSearch | SequenceSearch] = NearestSearch()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "match" in vars(cls):
            raise TypeError(f"{cls.__name__} derives from DescriptorAdapter and defines match(): a descriptor "
                            "adapter's matches come from its stages; derive from Matcher to match otherwise")

    def fit(self, training_images: np.ndarray, *, places: TrainingPlaces | None = None) -> None:
        """Learn from training images (never the evaluated query images) before describing.
        What is learned is used by :meth:`describe` only: :meth:`compare` sees features alone.

        Parameters
        ----------
        training_images : ndarray of uint8, shape (N, H, W)
        places : :class:`~placebench.adapters.places.TrainingPlaces` of the N images, given only to an
            adapter that declares :attr:`fit_needs_places` (coordinates float64 (N, D) with the
            distances within which frames show the same place and beyond which they show another).
        """
        raise NotImplementedError(f"{type(self).__name__} declares fits = True but does not implement fit()")

    def fitted_model(self) -> dict[str, np.ndarray]:
        """What :meth:`fit` learned, as named numeric arrays (names of letters, digits, ``_`` and
        ``-``), for the fit job to save; :meth:`load_model` of a new instance restores it."""
        raise NotImplementedError(f"{type(self).__name__} declares fits = True but does not implement fitted_model()")

    def load_model(self, model: dict[str, np.ndarray]) -> None:
        """Use the arrays :meth:`fitted_model` gave (read-only) as if :meth:`fit` had run."""
        raise NotImplementedError(f"{type(self).__name__} declares fits = True but does not implement load_model()")

    @abc.abstractmethod
    def describe(self, images: np.ndarray) -> np.ndarray:
        """Features of each image; row i depends on image i alone.

        Parameters
        ----------
        images : ndarray of uint8, shape (N, H, W)

        Returns
        -------
        ndarray of shape (N, ...) of a numeric dtype (the adapter states which), finite.
        """

    @abc.abstractmethod
    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        """Distances between a block of database features and a block of query features.

        Parameters
        ----------
        db_features : ndarray, shape (b, ...), rows of :meth:`describe`'s output for database images.
        query_features : ndarray, shape (q, ...), the same for query images.
        n_db : number of database images of the whole case (the block may hold fewer).

        Returns
        -------
        ndarray of float32, shape (b, q): rows database, columns query, lower is more similar; the
        distance of a pair must not depend on the other rows of the blocks.
        """

    def match(self, db: np.ndarray, query: np.ndarray) -> Matches:
        """The stages on a whole case: describe both sides, compare, search; the distances are
        checked first (:func:`placebench.adapters.validation.check_distance_matrix`)."""
        from placebench.adapters.validation import check_distance_matrix

        self.check_parameters()
        distances = self.compare(self.describe(db), self.describe(query), n_db=len(db))
        return search_distances(check_distance_matrix(distances, n_db=len(db), n_query=len(query)), self.search)


class DistanceAdapter(DescriptorAdapter):
    """A single-image method given as a distance between every database and every query image:
    its features are the images themselves, its compare is :meth:`distance_matrix`."""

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

    def describe(self, images: np.ndarray) -> np.ndarray:
        """The images themselves, uint8 (N, H, W)."""
        return images

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        return self.distance_matrix(db_features, query_features)


def search_distances(distances: np.ndarray, search: NearestSearch | SequenceSearch) -> Matches:
    """The matches ``search`` finds in a whole distance matrix (n, m), rows database, columns query."""
    if isinstance(search, SequenceSearch):
        from placebench.adapters.sequence import run_sequence_search

        return run_sequence_search(distances, search.params)
    return nearest_matches(distances)


#: How many database positions a single-image method ranks per query (recall@1..20).
RANKING_DEPTH = 20


def nearest_matches(distances: np.ndarray, *, depth: int = RANKING_DEPTH) -> Matches:
    """Best database row per query column; the score is that distance (ties take the first row),
    with the ``depth`` best rows per query (fewer if the database is smaller) as the ranking.

    The ranking of a query is the first ``depth`` rows of a stable sort of its column: the
    smallest distances, equal distances in row order, NaN last. Blocks of columns of at most
    :data:`SEARCH_BYTES` are searched (:func:`nearest_rows`) on the kernel threads
    (``PLACEBENCH_THREADS``), each in time linear in the rows.

    Parameters
    ----------
    distances : ndarray, shape (n, m), rows database, columns query.
    """
    if distances.ndim != 2:
        raise ValueError(f"distances must be a matrix (n, m), got shape {distances.shape}")
    n, m = distances.shape
    if n == 0:
        raise ValueError("no database images to match against")
    from placebench.adapters.seqslam.kernels import run_parallel, split_range, thread_count

    k = min(depth, n)
    threads = thread_count() if n * m >= PARALLEL_SEARCH else 1
    blocks = -(-m // max(1, SEARCH_BYTES // (distances.itemsize * n)))
    columns = split_range(m, -(-blocks // threads) * threads)
    found = run_parallel(lambda start, stop: nearest_rows(distances[:, start:stop], k=k), columns)
    ranking = np.concatenate(found) if found else np.empty((0, k), np.int64)
    best = ranking[:, 0].copy()
    score = distances[best, np.arange(m)].astype(np.float64)
    return Matches(matched_db_index=best, score=score, ranking=ranking)


#: Bytes of distances, at most, of a block of columns :func:`nearest_matches` searches at once
#: (unless one column is more): small enough for a CPU's cache.
SEARCH_BYTES = 8 << 20
#: Distances from which :func:`nearest_matches` searches blocks of columns on parallel threads.
PARALLEL_SEARCH = 1 << 20


def nearest_rows(strip: np.ndarray, *, k: int) -> np.ndarray:
    """The first ``k`` rows of a stable sort of each column of ``strip``.

    The rows of a column fall into k groups by their index modulo k; the largest of the groups'
    minima bounds the column's k-th smallest distance from above, and only the rows at or under
    that bound are sorted, by distance and then by row. A column with fewer than k rows under it
    (a group of NaN only) is sorted whole.

    Parameters
    ----------
    strip : ndarray, shape (n, b), with ``1 <= k <= n``.

    Returns
    -------
    ndarray of int64, shape (b, k): row indices, nearest first.
    """
    n, b = strip.shape
    bound = np.fmin.reduce(strip[:n - n % k].reshape(n // k, k, b), axis=0).max(axis=0)
    rows, cols = np.divmod(np.flatnonzero(strip <= bound), b)  # of a 1-D array: many times faster
    # rows come in increasing order: a stable sort by distance keeps equal distances in row order
    by_distance = np.argsort(strip[rows, cols], kind="stable")
    order = by_distance[np.argsort(cols[by_distance].astype(np.int16 if b < 2 ** 15 else np.int64), kind="stable")]
    counts = np.bincount(cols, minlength=b)
    found = np.empty((b, k), np.int64)
    enough = counts >= k
    found[enough] = rows[order[(np.cumsum(counts) - counts)[enough, None] + np.arange(k)]]
    for col in np.flatnonzero(~enough):  # fewer than k rows under the bound: NaN
        found[col] = np.argsort(strip[:, col], kind="stable")[:k]
    return found
