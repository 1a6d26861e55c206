"""The difference matrix: sums of absolute differences between every database and query image."""

from __future__ import annotations

import numpy as np

from placebench.adapters.seqslam import kernels

#: Database rows per thread task (a multiple of the kernels' 4-row tiles).
ROWS_PER_TASK = 256


def _flat(images: np.ndarray, name: str) -> np.ndarray:
    if images.dtype != np.uint8 or images.ndim != 3:
        raise ValueError(f"{name} must be uint8 of shape (N, H, W), got {images.dtype} {images.shape}")
    return np.ascontiguousarray(images).reshape(len(images), -1)


def difference_matrix(
    db: np.ndarray, query: np.ndarray, *, divisor: float = 1.0, out: np.ndarray | None = None
) -> np.ndarray:
    """``out[i, j] = float32(sum |db_i - query_j|) / float32(divisor)``.

    The sums are exact integers on every kernel path; the division is one IEEE float32
    division, so a block ``db[a:b]`` x ``query[c:d]`` computed on its own equals the same block
    of the whole matrix bit for bit (give the whole matrix's divisor).

    Parameters
    ----------
    db : ndarray of uint8, shape (n, H, W)
    query : ndarray of uint8, shape (m, H, W)
    divisor : OpenSeqSLAM divides by the number of database images; 1 gives the plain SAD.
    out : optional float32 array of shape (n, m) with contiguous rows (it may be a block view of
        a larger matrix) to write into.

    Returns
    -------
    ndarray of float32, shape (n, m): rows database, columns query.
    """
    a, b = _flat(db, "db"), _flat(query, "query")
    if a.shape[1] != b.shape[1] or db.shape[1:] != query.shape[1:]:
        raise ValueError(f"db images {db.shape[1:]} and query images {query.shape[1:]} differ in size")
    if out is None:
        out = np.empty((len(a), len(b)), np.float32)
    elif out.shape != (len(a), len(b)) or out.dtype != np.float32:
        raise ValueError(f"out must be float32 of shape {(len(a), len(b))}, got {out.dtype} {out.shape}")
    if len(a) == 0 or len(b) == 0:
        return out
    path, module = kernels.path_number(), kernels.native()
    parts = max(kernels.thread_count(), -(-len(a) // ROWS_PER_TASK))
    tasks = [(path, a[r0:r1], b, out[r0:r1], float(divisor)) for r0, r1 in kernels.split_range(len(a), parts, align=4)]
    kernels.run_parallel(module.sad, tasks)
    return out


def sad_matrix(db: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Exact sums of absolute differences, as float32 (exact below 2**24).

    Parameters
    ----------
    db : ndarray of uint8, shape (n, H, W)
    query : ndarray of uint8, shape (m, H, W)

    Returns
    -------
    ndarray of float32, shape (n, m): rows database, columns query.
    """
    return difference_matrix(db, query, divisor=1.0)
