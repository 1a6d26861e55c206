"""Descriptors computed elsewhere: one ``.npy`` file of shape (N, D) per image set.

An image set (the database or the query images of one case and view, crops included) is named by
:func:`image_set_digest`, the SHA-256 of its shape and pixels: its descriptors are
``<folder>/<digest>.npy``, row i for image i, and beside them ``<digest>.images.csv`` lists the
digest of each image (:func:`image_digests`) in row order. The workflow computes distances a
block of images at a time (tiles, spot checks), so the ``precomputed`` adapter finds each image's
row by the image's own digest. ``placebench export-views`` writes every image set of a
benchmark's cases with its ``.images.csv``; a method run elsewhere writes the ``.npy`` beside it.

Matches computed elsewhere are scored the same way: ``<folder>/<db digest>-<query digest>.csv``
in the format ``placebench match`` writes (``query_index,matched_db_index,score``, NaN where
there is no match), read by the ``precomputed-matches`` adapter under any protocol and view.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from placebench.atomic import atomic_path, write_text
from placebench.errors import InputError

#: Descriptor dtypes accepted (floating point, as descriptors are compared by distance).
DTYPES = (np.dtype(np.float16), np.dtype(np.float32), np.dtype(np.float64))
INDEX_SUFFIX = ".images.csv"


def _digest(images: np.ndarray) -> str:
    digest = hashlib.sha256((",".join(map(str, images.shape)) + ";").encode())
    digest.update(np.ascontiguousarray(images).tobytes())
    return digest.hexdigest()


def _check_images(images: np.ndarray) -> np.ndarray:
    if images.ndim != 3 or images.dtype != np.uint8:
        raise ValueError("images must be uint8 of shape (N, H, W)")
    return images


def image_set_digest(images: np.ndarray) -> str:
    """SHA-256 (hex) of a uint8 image stack of shape (N, H, W): its shape, then its pixels."""
    return _digest(_check_images(images))


def image_digests(images: np.ndarray) -> list[str]:
    """SHA-256 (hex) of each image of a uint8 stack (N, H, W): the image's (H, W), then its pixels."""
    return [_digest(image) for image in _check_images(images)]


def descriptor_path(folder: str | Path, images: np.ndarray) -> Path:
    """Where the descriptors of the image set ``images`` live under ``folder``."""
    return Path(folder) / f"{image_set_digest(images)}.npy"


def write_index(folder: str | Path, images: np.ndarray) -> Path:
    """Write ``<set digest>.images.csv`` (the digest of each image, in row order) under ``folder``."""
    path = Path(folder) / f"{image_set_digest(images)}{INDEX_SUFFIX}"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text("image_digest\n" + "".join(f"{d}\n" for d in image_digests(images)), path)
    return path


def write_descriptors(descriptors: np.ndarray, folder: str | Path, images: np.ndarray) -> Path:
    """Store ``descriptors`` (float (N, D), row i for image i) of ``images`` and their index under
    ``folder``, atomically; returns the ``.npy`` path."""
    descriptors = np.asarray(descriptors)
    if descriptors.ndim != 2 or len(descriptors) != len(images):
        raise ValueError(f"descriptors must have shape ({len(images)}, D), got {descriptors.shape}")
    write_index(folder, images)
    path = descriptor_path(folder, images)
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.save(handle, descriptors, allow_pickle=False)
    return path


def _load_set(path: Path, n_rows: int) -> np.ndarray:
    if not path.is_file():
        raise InputError(path, f"missing: the descriptors of the {n_rows} images its {INDEX_SUFFIX} lists")
    try:
        descriptors = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(path, f"not a plain .npy array ({exc})") from exc
    if not isinstance(descriptors, np.ndarray):
        raise InputError(path, "is an archive, not one .npy array")
    if descriptors.ndim != 2 or descriptors.shape[0] != n_rows or descriptors.shape[1] < 1:
        raise InputError(path, f"descriptors have shape {descriptors.shape}, expected ({n_rows}, D): "
                               "one row per image")
    if descriptors.dtype not in DTYPES:
        raise InputError(path, f"descriptors are {descriptors.dtype}, expected one of "
                               f"{', '.join(str(d) for d in DTYPES)}")
    if not np.isfinite(descriptors).all():
        raise InputError(path, f"holds {int((~np.isfinite(descriptors)).sum())} non-finite values")
    return descriptors


def _index(folder: Path) -> dict[str, tuple[Path, int, int]]:
    """image digest -> (descriptor file, row, rows in the file), from every index in ``folder``."""
    found: dict[str, tuple[Path, int, int]] = {}
    for index in sorted(folder.glob(f"*{INDEX_SUFFIX}")):
        digests = index.read_text().split()
        if not digests or digests[0] != "image_digest":
            raise InputError(index, "expected the header image_digest")
        rows = digests[1:]
        target = index.with_name(index.name.removesuffix(INDEX_SUFFIX) + ".npy")
        for row, digest in enumerate(rows):
            found.setdefault(digest, (target, row, len(rows)))
    return found


def read_descriptors(folder: str | Path, images: np.ndarray) -> np.ndarray:
    """The descriptors of ``images`` (uint8 (N, H, W)) from ``folder``: float (N, D), each image's row
    found by its digest in any image set stored there (the set's dtype kept when there is one).

    Raises InputError naming the file when one is missing, not a plain ``.npy`` array, not one row
    per listed image, not floating point, or holds a non-finite value; naming the folder when an
    image is in no stored set or the sets disagree in their dimension.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "descriptor folder not found")
    index = _index(folder)
    digests = image_digests(images)
    absent = [i for i, d in enumerate(digests) if d not in index]
    if absent:
        raise InputError(folder, f"no descriptors for {len(absent)} of {len(images)} images "
                                 f"{images.shape[2]}x{images.shape[1]} (first: image {absent[0]}); "
                                 "placebench export-views lists every image set a benchmark needs")
    loaded: dict[Path, np.ndarray] = {}
    rows = []
    for digest in digests:
        path, row, n_rows = index[digest]
        if path not in loaded:
            loaded[path] = _load_set(path, n_rows)
        rows.append(loaded[path][row])
    widths = {array.shape[1] for array in loaded.values()}
    if len(widths) > 1:
        raise InputError(folder, f"descriptor files of these images differ in dimension ({sorted(widths)})")
    return np.stack(rows)


def matches_path(folder: str | Path, db: np.ndarray, query: np.ndarray) -> Path:
    """Where the matches of ``query`` against ``db`` live under ``folder``."""
    return Path(folder) / f"{image_set_digest(db)}-{image_set_digest(query)}.csv"


def read_matches_csv(path: str | Path, *, n_db: int, n_query: int):
    """:class:`~placebench.adapters.Matches` from a ``query_index,matched_db_index,score`` CSV with one
    row per query in order; InputError naming the file for any other content."""
    import pandas as pd  # imported here: the registry imports this module through the precomputed adapters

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
