"""Local contrast enhancement of the difference matrix, whole or by blocks of database rows.

Each database row i is normalised over the window of rows ``max(0, i - R/2) .. min(n-1, i + R/2)``:
``(D[i, j] - mean) / std`` per query column, with mean and sample std accumulated in float32 row
by row in increasing order (as Octave does for single arrays), then the global minimum (NaN
ignored) is subtracted.

For tiling, :func:`enhance_rows` computes rows ``a..b`` from the rows ``a - R/2 .. b + R/2``
(the halo) of D; the minima of all blocks give the global minimum, and
:func:`subtract_minimum` finishes each block. The results do not depend on the block sizes.
"""

from __future__ import annotations

import numpy as np

from placebench.adapters.seqslam import kernels

#: Query columns per thread task in the in-place enhancement (a multiple of the kernel segment).
COLUMNS_PER_TASK = 2048


def half_window(R: int) -> int:
    """R/2 for an even contrast window ``R >= 0`` (the original indexes rows i - R/2 .. i + R/2)."""
    if R < 0 or R % 2:
        raise ValueError(f"the contrast window R must be an even number >= 0, got {R}")
    return R // 2


def _check(d: np.ndarray, name: str) -> None:
    if d.dtype != np.float32 or d.ndim != 2 or (d.shape[0] > 1 and d.strides[1] != 4):
        raise ValueError(f"{name} must be float32 of shape (n, m) with contiguous rows, got {d.dtype} {d.shape}")


def _column_tasks(width: int) -> list[tuple[int, int]]:
    parts = max(kernels.thread_count(), -(-width // COLUMNS_PER_TASK))
    return kernels.split_range(width, parts, align=16)


def enhance_rows(
    d: np.ndarray, *, rows: tuple[int, int], first_row: int, n_rows: int, R: int = 10, out: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """Enhanced rows ``rows[0] .. rows[1] - 1`` of a difference matrix with ``n_rows`` rows, before
    the minimum is subtracted.

    Parameters
    ----------
    d : ndarray of float32, shape (k, m): rows ``first_row .. first_row + k - 1`` of D. They must
        include the halo ``max(0, a - R/2) .. min(n_rows - 1, b - 1 + R/2)``.
    rows : (a, b), the rows to compute (0-based, b exclusive).
    first_row : the index in D of ``d``'s first row.
    n_rows : number of rows (database images) of the whole D, for the windows at its ends.
    out : optional float32 (b - a, m) array to write into.

    Returns
    -------
    (ndarray of float32, shape (b - a, m), the block's minimum: NaN ignored, NaN if it holds no
    number). Combine the blocks' minima with :func:`combine_minima`.
    """
    _check(d, "d")
    a, b = rows
    half = half_window(R)
    if out is None:
        out = np.empty((b - a, d.shape[1]), np.float32)
    _check(out, "out")
    if out.shape != (b - a, d.shape[1]):
        raise ValueError(f"out must have shape {(b - a, d.shape[1])}, got {out.shape}")
    if b <= a or d.shape[1] == 0:
        return out, float("nan")
    path, module = kernels.path_number(), kernels.native()
    tasks = [
        (path, d[:, c0:c1], first_row, n_rows, out[:, c0:c1], a, b, half) for c0, c1 in _column_tasks(d.shape[1])
    ]
    return out, combine_minima(kernels.run_parallel(module.enhance_block, tasks))


def combine_minima(minima: list[float]) -> float:
    """The global minimum from blocks' minima, NaN ignored (NaN if every block is all NaN)."""
    return float(np.fmin.reduce(np.asarray(minima, dtype=np.float32))) if len(minima) else float("nan")


def subtract_minimum(d: np.ndarray, minimum: float, *, out: np.ndarray | None = None) -> np.ndarray:
    """``d - minimum`` in float32; with ``out=d`` it works in place."""
    _check(d, "d")
    if out is None:
        out = d.copy()
    elif out is not d:
        _check(out, "out")
        np.copyto(out, d)
    path, module = kernels.path_number(), kernels.native()
    tasks = [(path, out[r0:r1], float(np.float32(minimum))) for r0, r1 in kernels.split_range(len(out), 4 * kernels.thread_count())]
    kernels.run_parallel(module.subtract, tasks)
    return out


def enhance_contrast(d: np.ndarray, *, R: int = 10, out: np.ndarray | None = None) -> np.ndarray:
    """The whole local contrast enhancement, minimum subtracted.

    Parameters
    ----------
    d : ndarray of float32, shape (n, m), rows database, columns query.
    R : even contrast window; each row is normalised over R + 1 rows (fewer at the ends).
    out : ``d`` itself to enhance in place (no second n x m matrix is allocated), or any float32
        (n, m) array; by default a new array.

    Returns
    -------
    ndarray of float32, shape (n, m)
    """
    _check(d, "d")
    half = half_window(R)
    if out is None:
        out = d.copy()
    elif out is not d:
        _check(out, "out")
        np.copyto(out, d)
    if out.size == 0:
        return out
    path, module = kernels.path_number(), kernels.native()
    tasks = [(path, out[:, c0:c1], half) for c0, c1 in _column_tasks(out.shape[1])]
    minimum = combine_minima(kernels.run_parallel(module.enhance_inplace, tasks))
    return subtract_minimum(out, minimum, out=out)
