"""VPR-Bench's ground truth: ``ground_truth_new.npy`` beside ``ref/`` and ``query/``.

The file is a pickled numpy object array of shape (n_query, 2), rows
``[query_index, [reference indices]]``. Pickles can run arbitrary code, so it is read with the
unpickler of :mod:`placebench.truth.gtfiles`, which refuses every global but the ones numpy needs.

Published files have defects: Gardens Point's names reference indices 200 and 201 of a
200-image set. A reference index outside the database is reported with the file and the rows
naming it, and then refused (``out_of_range="refuse"``, the default) or dropped with a counted
:class:`GroundTruthFileWarning` (``out_of_range="clip"``).
"""

from __future__ import annotations

import io
import pickle
import warnings
from pathlib import Path

import numpy as np

from placebench.errors import InputError
from placebench.truth.groundtruth import GroundTruth, from_pairs
from placebench.truth.gtfiles import _ArrayOnlyUnpickler

OUT_OF_RANGE = ("refuse", "clip")


class GroundTruthFileWarning(UserWarning):
    """A defect of a ground-truth file that was repaired as asked (its message names the file)."""


def read_object_array(path: str | Path) -> np.ndarray:
    """The array of a ``.npy`` file, unpickling object arrays without running their code."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            version = np.lib.format.read_magic(handle)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            shape, fortran, dtype = read_header(handle)
            if dtype.hasobject:
                array = _ArrayOnlyUnpickler(io.BytesIO(handle.read())).load()
            else:
                array = np.fromfile(handle, dtype=dtype, count=int(np.prod(shape))).reshape(
                    shape, order="F" if fortran else "C")
    except FileNotFoundError as exc:
        raise InputError(path, "ground-truth file not found") from exc
    except (ValueError, pickle.UnpicklingError, EOFError) as exc:
        raise InputError(path, f"not a numpy ground-truth array ({exc})") from exc
    if not isinstance(array, np.ndarray):
        raise InputError(path, f"holds a {type(array).__name__}, not a numpy array")
    return array


def _rows(array: np.ndarray, path: Path) -> list[tuple[int, np.ndarray]]:
    if array.ndim != 2 or array.shape[1] != 2:
        raise InputError(path, f"expected an object array of shape (n_query, 2), found shape {array.shape}")
    rows = []
    for row, (query, refs) in enumerate(array):
        if isinstance(query, (list, tuple, np.ndarray)) or not isinstance(refs, (list, tuple, np.ndarray)):
            raise InputError(path, f"row {row} is not [query_index, [reference indices]]")
        try:
            refs = np.asarray(refs, dtype=np.float64).reshape(-1)
            query = float(query)
        except (TypeError, ValueError) as exc:
            raise InputError(path, f"row {row} holds something other than indices ({exc})") from exc
        if not (np.isfinite(query) and query == int(query)) or np.any(refs != np.round(refs)):
            raise InputError(path, f"row {row} holds an index that is not a whole number")
        rows.append((int(query), refs.astype(np.int64)))
    return rows


def read_vprbench_npy(path: str | Path, *, n_db: int, n_query: int, out_of_range: str = "refuse") -> GroundTruth:
    """Ground truth from VPR-Bench's ``ground_truth_new.npy``.

    Parameters
    ----------
    path : the file.
    n_db, n_query : images in ``ref/`` and ``query/``.
    out_of_range : ``"refuse"`` (an InputError naming the file and its rows) or ``"clip"`` (drop
        those indices with one :class:`GroundTruthFileWarning` that counts them; the count is also
        in ``counts["dropped_out_of_range"]``) for reference indices outside ``0..n_db - 1``.

    Returns
    -------
    GroundTruth of kind ``"pairs"``; a query index outside ``0..n_query - 1`` is always refused.
    """
    if out_of_range not in OUT_OF_RANGE:
        raise ValueError(f"out_of_range must be one of {', '.join(OUT_OF_RANGE)}, got {out_of_range!r}")
    path = Path(path)
    rows = _rows(read_object_array(path), path)
    if len(rows) != n_query:
        raise InputError(path, f"has {len(rows)} rows for {n_query} query images")
    queries, dbs, bad_rows, bad_values = [], [], [], []
    for row, (query, refs) in enumerate(rows):
        if not 0 <= query < n_query:
            raise InputError(path, f"row {row}: query index {query} outside 0..{n_query - 1}")
        outside = (refs < 0) | (refs >= n_db)
        if outside.any():
            bad_rows.append(row)
            bad_values.extend(int(v) for v in refs[outside])
        inside = refs[~outside]
        queries.extend([query] * len(inside))
        dbs.extend(int(v) for v in inside)
    counts = {}
    if bad_rows:
        what = (f"rows {', '.join(map(str, bad_rows))} name {len(bad_values)} reference indices outside "
                f"0..{n_db - 1} of a {n_db}-image database ({', '.join(map(str, sorted(set(bad_values))))})")
        if out_of_range == "refuse":
            raise InputError(path, f"{what}; give out_of_range: clip to drop them")
        warnings.warn(f"{path}: {what}; dropped them (out_of_range: clip)", GroundTruthFileWarning, stacklevel=2)
        counts["dropped_out_of_range"] = len(bad_values)
    return from_pairs(np.asarray(queries, np.int64), np.asarray(dbs, np.int64), n_db=n_db, n_query=n_query,
                      kind="pairs", counts=counts,
                      tolerance={"rule": "explicit pairs", "source": path.name})
