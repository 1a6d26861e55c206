"""The VPR tutorial's ground truth: ``GT.npz`` with boolean ``GThard`` and ``GTsoft`` matrices of
shape (n_db, n_query), database rows by query columns.

``GThard[d, q]`` says database image d shows query q's place; ``GTsoft`` is the wider set whose
matches are neither counted correct nor wrong (docs/metrics.md, "Soft ground truth"). ``GThard``
must lie inside ``GTsoft``. The file is read with ``allow_pickle=False``: no code runs.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from placebench.errors import InputError
from placebench.truth.groundtruth import GroundTruth, from_pairs
from placebench.truth.softtruth import HardSoft


def _matrix(archive, name: str, path: Path, shape: tuple[int, int]) -> np.ndarray:
    if name not in archive.files:
        raise InputError(path, f"has no {name} matrix (found {', '.join(archive.files) or 'none'})")
    try:
        matrix = archive[name]
    except ValueError as exc:
        raise InputError(path, f"{name} is not a plain array ({exc})") from exc
    if matrix.ndim != 2:
        raise InputError(path, f"{name} has shape {matrix.shape}, expected (n_db, n_query)")
    if matrix.shape != shape:
        raise InputError(path, f"{name} has shape {matrix.shape}, expected (n_db, n_query) = {shape}")
    if matrix.dtype != bool and not (np.issubdtype(matrix.dtype, np.integer) and np.isin(matrix, (0, 1)).all()):
        raise InputError(path, f"{name} is {matrix.dtype}, not a boolean matrix")
    return matrix.astype(bool)


def read_tutorial_npz(path: str | Path, *, n_db: int, n_query: int) -> HardSoft:
    """Hard and soft ground truth from a ``GT.npz`` (``GThard``, ``GTsoft``: bool (n_db, n_query)).

    Both are of kind ``"pairs"`` and name no single correct match (``reference_db`` is -1).
    """
    path = Path(path)
    try:
        archive = np.load(path, allow_pickle=False)
    except FileNotFoundError as exc:
        raise InputError(path, "ground-truth file not found") from exc
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(path, f"not a readable .npz archive ({exc})") from exc
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise InputError(path, "is a single array, not an .npz archive with GThard and GTsoft")
    with archive:
        hard = _matrix(archive, "GThard", path, (n_db, n_query))
        soft = _matrix(archive, "GTsoft", path, (n_db, n_query))
    outside = hard & ~soft
    if outside.any():
        d, q = np.argwhere(outside)[0]
        raise InputError(path, f"GThard holds {int(outside.sum())} pairs that GTsoft lacks (first: database {d}, "
                               f"query {q}); the soft set must contain the hard one")

    def truth(matrix: np.ndarray, name: str) -> GroundTruth:
        db, query = np.nonzero(matrix)
        return from_pairs(query.astype(np.int64), db.astype(np.int64), n_db=n_db, n_query=n_query, kind="pairs",
                          tolerance={"rule": f"explicit pairs ({name})", "source": path.name})

    return HardSoft(truth(hard, "GThard"), truth(soft, "GTsoft"))
