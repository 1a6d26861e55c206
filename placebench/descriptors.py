"""Descriptors computed elsewhere: one ``.npy`` file of shape (N, D) per image set.

An image set (the database or the query images of one case and view, crops included) is named by
:func:`image_set_digest`, the SHA-256 of its shape and pixels, so the file for a set is
``<folder>/<digest>.npy`` whichever case, view or traversal it came from. ``placebench
export-views`` writes every image set of a benchmark's cases with its digest; a method run
elsewhere writes one descriptor file per set, and the ``precomputed`` adapter reads them back.

Matches computed elsewhere are scored the same way: ``<folder>/<db digest>-<query digest>.csv``
in the format ``placebench match`` writes (``query_index,matched_db_index,score``, NaN where
there is no match), read by the ``precomputed-matches`` adapter under any protocol and view.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd

from placebench.atomic import atomic_path
from placebench.errors import InputError

#: Descriptor dtypes accepted (floating point, as descriptors are compared by distance).
DTYPES = (np.dtype(np.float16), np.dtype(np.float32), np.dtype(np.float64))


def image_set_digest(images: np.ndarray) -> str:
    """SHA-256 (hex) of a uint8 image stack of shape (N, H, W): its shape, then its pixels."""
    images = np.ascontiguousarray(images)
    if images.ndim != 3 or images.dtype != np.uint8:
        raise ValueError("images must be uint8 of shape (N, H, W)")
    digest = hashlib.sha256(("%d,%d,%d;" % images.shape).encode())
    digest.update(images.tobytes())
    return digest.hexdigest()


def descriptor_path(folder: str | Path, images: np.ndarray) -> Path:
    """Where the descriptors of ``images`` live under ``folder``."""
    return Path(folder) / f"{image_set_digest(images)}.npy"


def write_descriptors(descriptors: np.ndarray, folder: str | Path, images: np.ndarray) -> Path:
    """Store ``descriptors`` (float (N, D), row i for image i) of ``images`` under ``folder``, atomically."""
    descriptors = np.asarray(descriptors)
    if descriptors.ndim != 2 or len(descriptors) != len(images):
        raise ValueError(f"descriptors must have shape ({len(images)}, D), got {descriptors.shape}")
    path = descriptor_path(folder, images)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.save(handle, descriptors, allow_pickle=False)
    return path


def read_descriptors(folder: str | Path, images: np.ndarray) -> np.ndarray:
    """The descriptors of ``images`` (uint8 (N, H, W)) from ``folder``: float (N, D), as stored.

    Raises InputError naming the file when it is missing, not a plain ``.npy`` array, not N x D for
    the N images, not floating point, or holds a non-finite value.
    """
    path = descriptor_path(folder, images)
    if not path.is_file():
        raise InputError(path, f"no descriptors for this image set of {len(images)} images "
                               f"{images.shape[2]}x{images.shape[1]} (placebench export-views names every set)")
    try:
        descriptors = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(path, f"not a plain .npy array ({exc})") from exc
    if not isinstance(descriptors, np.ndarray):
        raise InputError(path, "is an archive, not one .npy array")
    if descriptors.ndim != 2 or descriptors.shape[0] != len(images) or descriptors.shape[1] < 1:
        raise InputError(path, f"descriptors have shape {descriptors.shape}, expected ({len(images)}, D): "
                               "one row per image")
    if descriptors.dtype not in DTYPES:
        raise InputError(path, f"descriptors are {descriptors.dtype}, expected one of "
                               f"{', '.join(str(d) for d in DTYPES)}")
    if not np.isfinite(descriptors).all():
        raise InputError(path, f"holds {int((~np.isfinite(descriptors)).sum())} non-finite values")
    return descriptors


def matches_path(folder: str | Path, db: np.ndarray, query: np.ndarray) -> Path:
    """Where the matches of ``query`` against ``db`` live under ``folder``."""
    return Path(folder) / f"{image_set_digest(db)}-{image_set_digest(query)}.csv"


def read_matches_csv(path: str | Path, *, n_db: int, n_query: int):
    """:class:`~placebench.adapters.Matches` from a ``query_index,matched_db_index,score`` CSV with one
    row per query in order; InputError naming the file for any other content."""
    from placebench.adapters import Matches

    path = Path(path)
    if not path.is_file():
        raise InputError(path, f"no matches for this case and view ({n_query} queries against {n_db} images)")
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not a readable CSV ({exc})") from exc
    if list(frame.columns) != ["query_index", "matched_db_index", "score"]:
        raise InputError(path, "expected the header query_index,matched_db_index,score, found "
                               f"{','.join(map(str, frame.columns))}")
    numeric = frame.apply(pd.to_numeric, errors="coerce")
    if len(frame) != n_query or not np.array_equal(numeric["query_index"].to_numpy(), np.arange(n_query)):
        raise InputError(path, f"must hold one row per query, query_index 0..{n_query - 1} in order "
                               f"({len(frame)} rows found)")
    index, score = numeric["matched_db_index"].to_numpy(np.float64), numeric["score"].to_numpy(np.float64)
    matched = np.isfinite(index)
    bad = matched & ((index != np.round(index)) | (index < 0) | (index >= n_db))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise InputError(path, f"row {row + 2}: matched_db_index {frame['matched_db_index'][row]} is not a "
                               f"position in 0..{n_db - 1}")
    lost = matched != np.isfinite(score)
    if lost.any():
        row = int(np.flatnonzero(lost)[0])
        raise InputError(path, f"row {row + 2}: a match needs a finite score and no match a NaN one")
    return Matches(np.where(matched, index, -1).astype(np.int64), np.where(matched, score, np.nan))
