"""Checks of what an adapter returns, made where placebench receives it.

An adapter is code placebench does not control. Whatever it returns is checked before it is
used: a distance matrix must be finite floating point of shape (n_db, n_query), matches must
be :class:`~placebench.adapters.Matches` of one int64 index in ``-1 .. n_db - 1`` and one finite
score per matched query. The images an adapter receives are read-only, so an adapter that writes
into them fails at once instead of corrupting the next view or tile. Any failure becomes an
:class:`AdapterError` naming the adapter, the case and the view, so that one broken adapter fails
its own job with a message that says where to look.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np

from placebench.adapters import Matches
from placebench.errors import AdapterError

__all__ = ["AdapterError", "ContractViolation", "check_distance_matrix", "check_features", "check_matches", "check_reproducible",
           "guard", "read_only"]


class ContractViolation(ValueError):
    """What is wrong with an adapter's output (without saying which adapter: see :func:`guard`)."""


def read_only(images: np.ndarray) -> np.ndarray:
    """A read-only view of ``images`` (no copy): writing into it raises ``ValueError``."""
    view = images.view()
    view.flags.writeable = False
    return view


def check_distance_matrix(distances: object, *, n_db: int, n_query: int) -> np.ndarray:
    """``distances`` as returned by ``distance_matrix``, checked; returned unchanged.

    It must be a floating-point ndarray of shape ``(n_db, n_query)`` (rows database, columns
    query) with finite entries. Raises :class:`ContractViolation` saying what is wrong.
    """
    if not isinstance(distances, np.ndarray):
        raise ContractViolation(f"distance_matrix returned {type(distances).__name__}, not a numpy array")
    if distances.shape != (n_db, n_query):
        hint = " (transposed? rows must be database images, columns query images)" \
            if distances.shape == (n_query, n_db) else ""
        raise ContractViolation(
            f"distance_matrix returned shape {distances.shape}, expected ({n_db}, {n_query}){hint}")
    if not np.issubdtype(distances.dtype, np.floating):
        raise ContractViolation(f"distance_matrix returned {distances.dtype} values, expected float32")
    finite = np.isfinite(distances)
    if not finite.all():
        bad = np.argwhere(~finite)
        row, col = (int(v) for v in bad[0])
        raise ContractViolation(
            f"distance_matrix returned {len(bad)} non-finite distances (NaN or infinite), first at database "
            f"{row}, query {col}: {distances[row, col]}")
    return distances


def check_features(features: object, *, n_images: int) -> np.ndarray:
    """``features`` as returned by ``describe`` for ``n_images`` images, checked; returned unchanged.

    It must be a numeric ndarray (integer or floating point) with one row per image, finite.
    Raises :class:`ContractViolation` saying what is wrong.
    """
    if not isinstance(features, np.ndarray):
        raise ContractViolation(f"describe returned {type(features).__name__}, not a numpy array")
    if features.ndim < 1 or len(features) != n_images:
        raise ContractViolation(f"describe returned shape {features.shape} for {n_images} images: "
                                f"it must have one row per image, shape ({n_images}, ...)")
    if not (np.issubdtype(features.dtype, np.integer) or np.issubdtype(features.dtype, np.floating)):
        raise ContractViolation(f"describe returned {features.dtype} values, expected an integer or floating dtype")
    if np.issubdtype(features.dtype, np.floating) and not np.isfinite(features).all():
        first = int(np.argwhere(~np.isfinite(features.reshape(n_images, -1)))[0][0])
        raise ContractViolation(f"describe returned non-finite features (NaN or infinite), first for image {first}")
    return features


#: Database and query images of the spot check of :func:`check_reproducible`.
SPOT_CHECK_SIZE = 4


def check_reproducible(distance, db: np.ndarray, query: np.ndarray, distances: np.ndarray) -> None:
    """Compute the distances of the first few database and query images again and compare.

    ``distance(db, query)`` is the block function that gave ``distances`` for all of ``db`` and
    ``query``. The same pairs must get the same distances (to float32 rounding) whatever the
    other images of the call: random output, or output that depends on the batch, is refused.
    """
    rows, cols = min(SPOT_CHECK_SIZE, len(db)), min(SPOT_CHECK_SIZE, len(query))
    if rows == 0 or cols == 0:
        return
    again = check_distance_matrix(distance(db[:rows], query[:cols]), n_db=rows, n_query=cols)
    first = distances[:rows, :cols]
    tolerance = 1e-4 * np.maximum(np.abs(first), np.abs(again)) + 1e-6
    if not np.all(np.abs(np.asarray(again, np.float64) - first) <= tolerance):
        worst = float(np.max(np.abs(np.asarray(again, np.float64) - first)))
        raise ContractViolation(
            f"distance_matrix is not reproducible: the distances of the same {rows}x{cols} image pairs, computed "
            f"again in a smaller call, differ by up to {worst:.6g}; distances must be deterministic and must not "
            "depend on the other images of the call")


def check_matches(found: object, *, n_db: int, n_query: int) -> Matches:
    """``found`` as returned by ``match``, checked; returned unchanged.

    It must be :class:`Matches` with ``n_query`` entries, ``matched_db_index`` int64 in
    ``-1 .. n_db - 1`` and a finite float score for every matched query (NaN for the unmatched).
    Raises :class:`ContractViolation` saying what is wrong.
    """
    if not isinstance(found, Matches):
        raise ContractViolation(f"match returned {type(found).__name__}, not placebench.adapters.Matches")
    index, score = found.matched_db_index, found.score
    if not isinstance(index, np.ndarray) or index.dtype != np.int64:
        raise ContractViolation(f"matched_db_index must be an int64 array, got {getattr(index, 'dtype', type(index))}")
    if not isinstance(score, np.ndarray) or not np.issubdtype(score.dtype, np.floating):
        raise ContractViolation(f"score must be a floating-point array, got {getattr(score, 'dtype', type(score))}")
    if len(found) != n_query:
        raise ContractViolation(f"match returned {len(found)} matches for {n_query} queries")
    outside = (index < -1) | (index >= n_db)
    if outside.any():
        first = int(np.flatnonzero(outside)[0])
        raise ContractViolation(
            f"matched_db_index {int(index[first])} of query {first} lies outside -1 .. {n_db - 1}")
    matched = index >= 0
    bad = matched & ~np.isfinite(score)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise ContractViolation(
            f"{int(bad.sum())} matched queries have a non-finite score, first query {first}: {score[first]}")
    return found


@contextlib.contextmanager
def guard(adapter: str, *, case: str | None = None, view: str | None = None) -> Iterator[None]:
    """Turn any exception inside the block into an :class:`AdapterError` that names the adapter,
    the case and the view (the original exception is kept as its cause)."""
    try:
        yield
    except AdapterError:
        raise
    except Exception as exc:  # an adapter may raise anything
        where = ", ".join(part for part in (f"case {case}" if case else "", f"view {view}" if view else "") if part)
        prefix = f"adapter {adapter!r}" + (f" ({where})" if where else "")
        kind = "" if isinstance(exc, ContractViolation) else f"{type(exc).__name__}: "
        raise AdapterError(f"{prefix}: {kind}{exc}") from exc
