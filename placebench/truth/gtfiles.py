"""Ground truth from files that other people made: a pairs CSV, and the Corridor dataset's
pickled array. Both are converted once into :class:`~placebench.truth.groundtruth.GroundTruth`.

The Corridor file is a pickled numpy object array. Pickles can run arbitrary code, so it is read
with an unpickler that refuses every global except the three numpy needs to rebuild an array.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np
import pandas as pd

from placebench.errors import InputError
from placebench.truth.groundtruth import GroundTruth, from_pairs

_ALLOWED_GLOBALS = {
    ("numpy", "dtype"): np.dtype,
    ("numpy", "ndarray"): np.ndarray,
    ("numpy.core.multiarray", "_reconstruct"): np._core.multiarray._reconstruct,
    ("numpy._core.multiarray", "_reconstruct"): np._core.multiarray._reconstruct,
}


class _ArrayOnlyUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        try:
            return _ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f"refusing to load {module}.{name}") from None


def _pairs_to_gt(query, db, *, n_db: int, n_query: int, source: Path, kind: str) -> GroundTruth:
    query = np.asarray(query, dtype=np.int64)
    db = np.asarray(db, dtype=np.int64)
    bad_q = (query < 0) | (query >= n_query)
    bad_d = (db < 0) | (db >= n_db)
    if bad_q.any():
        raise InputError(source, f"query index {int(query[bad_q][0])} outside 0..{n_query - 1} "
                                 f"({int(bad_q.sum())} such rows)")
    if bad_d.any():
        raise InputError(source, f"database index {int(db[bad_d][0])} outside 0..{n_db - 1} "
                                 f"({int(bad_d.sum())} such rows)")
    return from_pairs(query, db, n_db=n_db, n_query=n_query, kind=kind,
                      tolerance={"rule": "explicit pairs", "source": source.name})


def read_pairs_csv(path: str | Path, *, n_db: int, n_query: int) -> GroundTruth:
    """Ground truth from a CSV with header ``query_index,db_index`` (0-based positions, one row per true pair)."""
    path = Path(path)
    try:
        frame = pd.read_csv(path)
    except FileNotFoundError as exc:
        raise InputError(path, "ground-truth file not found") from exc
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(path, f"not a readable CSV ({exc})") from exc
    if list(frame.columns) != ["query_index", "db_index"]:
        raise InputError(path, f"expected the header query_index,db_index, found {','.join(map(str, frame.columns))}")
    numeric = frame.apply(pd.to_numeric, errors="coerce")
    bad = numeric.isna().any(axis=1) | (numeric % 1 != 0).any(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(path, f"row {row + 2} is not two whole numbers: {frame.iloc[row].tolist()}")
    return _pairs_to_gt(numeric["query_index"], numeric["db_index"], n_db=n_db, n_query=n_query, source=path,
                        kind="pairs")


def read_corridor_npy(path: str | Path, *, n_db: int, n_query: int) -> GroundTruth:
    """Ground truth from the Corridor dataset's ``ground_truth_new.npy``.

    The file holds an object array of shape (n_query, 2) whose rows are
    ``[query_index, [correct reference indices]]``.
    """
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            version = np.lib.format.read_magic(handle)
            read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            header = read_header(handle)
            array = _ArrayOnlyUnpickler(io.BytesIO(handle.read())).load() if header[2].hasobject else None
    except FileNotFoundError as exc:
        raise InputError(path, "ground-truth file not found") from exc
    except (ValueError, pickle.UnpicklingError, EOFError) as exc:
        raise InputError(path, f"not a numpy ground-truth array ({exc})") from exc
    if array is None or not isinstance(array, np.ndarray) or array.ndim != 2 or array.shape[1] != 2:
        shape = getattr(array, "shape", header[0])
        raise InputError(path, f"expected an object array of shape (n_query, 2), found shape {shape}")
    if array.shape[0] != n_query:
        raise InputError(path, f"has {array.shape[0]} rows for {n_query} query images")
    queries, dbs = [], []
    for row, (query, refs) in enumerate(array):
        if not isinstance(refs, (list, tuple, np.ndarray)) or isinstance(query, (list, tuple, np.ndarray)):
            raise InputError(path, f"row {row} is not [query_index, [reference indices]]")
        for ref in refs:
            queries.append(int(query))
            dbs.append(int(ref))
    return _pairs_to_gt(queries, dbs, n_db=n_db, n_query=n_query, source=path, kind="pairs")


def read_pairs_file(path: str | Path, *, fmt: str, n_db: int, n_query: int,
                    out_of_range: str = "refuse") -> GroundTruth:
    """Dispatch on the definition's ``format``: ``csv``, ``corridor-npy``, ``vpr-bench`` (its
    ``out_of_range`` option: ``refuse`` or ``clip``) or ``vpr-tutorial`` (the hard set, ``GThard``)."""
    if fmt == "vpr-bench":
        from placebench.data.readers.vprbench import read_vprbench_npy

        return read_vprbench_npy(path, n_db=n_db, n_query=n_query, out_of_range=out_of_range)
    if fmt == "vpr-tutorial":
        from placebench.data.readers.tutorial import read_tutorial_npz

        return read_tutorial_npz(path, n_db=n_db, n_query=n_query).hard
    readers = {"csv": read_pairs_csv, "corridor-npy": read_corridor_npy}
    return readers[fmt](path, n_db=n_db, n_query=n_query)


def write_pairs_csv(gt: GroundTruth, path: str | Path) -> None:
    """Write ``gt``'s pairs as ``query_index,db_index`` CSV, atomically."""
    from placebench.atomic import atomic_path

    with atomic_path(path) as tmp:
        pd.DataFrame({"query_index": gt.query_pos, "db_index": gt.db_pos}).to_csv(tmp, index=False)
