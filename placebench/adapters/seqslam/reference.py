"""A plain-numpy implementation of OpenSeqSLAM, written line by line from the specification.

It is slow (Python loops over queries) and exists only to check the fast path: every
accumulation is done in the order and precision the specification states, so the fast kernels
must agree with it bit for bit. Indices are 0-based; the database is the rows, the queries the
columns of every matrix.
"""

from __future__ import annotations

import math

import numpy as np

from placebench.adapters.seqslam.search import NO_ALTERNATIVE_RATIO


def patch_normalise(images: np.ndarray, *, patch_size: int = 8, flat_to_127: bool = False) -> np.ndarray:
    """Patch normalisation of grey images, as OpenSeqSLAM computes it.

    Parameters
    ----------
    images : ndarray of uint8, shape (N, H, W)
    patch_size : side of the non-overlapping square tiles; pixels beyond the last whole tile
        keep their grey value.
    flat_to_127 : map tiles of zero variance to 127 instead of the original's 0.

    Returns
    -------
    ndarray of uint8, shape (N, H, W)
    """
    out = images.copy()
    n_images, height, width = images.shape
    for y in range(0, height - patch_size + 1, patch_size):
        for x in range(0, width - patch_size + 1, patch_size):
            tile = images[:, y : y + patch_size, x : x + patch_size].reshape(n_images, -1).astype(np.float64)
            mean = tile.sum(axis=1, keepdims=True) / tile.shape[1]
            std = np.sqrt(((tile - mean) ** 2).sum(axis=1, keepdims=True) / (tile.shape[1] - 1))
            with np.errstate(divide="ignore", invalid="ignore"):
                z = (tile - mean) / std
            magnitude = np.abs(z)
            rounded = np.sign(z) * np.where(magnitude - np.floor(magnitude) >= 0.5, np.ceil(magnitude), np.floor(magnitude))
            value = 127.0 + rounded
            flat_value = 127.0 if flat_to_127 else 0.0
            value = np.where(np.isnan(value), flat_value, np.clip(value, 0.0, 255.0))
            out[:, y : y + patch_size, x : x + patch_size] = value.astype(np.uint8).reshape(n_images, patch_size, patch_size)
    return out


def difference_matrix(db: np.ndarray, query: np.ndarray) -> np.ndarray:
    """``D[i, j] = sum |query_j - db_i| / n`` in float32 (n = number of database images).

    Parameters
    ----------
    db : ndarray of uint8, shape (n, H, W)
    query : ndarray of uint8, shape (m, H, W)

    Returns
    -------
    ndarray of float32, shape (n, m)
    """
    a = db.reshape(len(db), -1).astype(np.int64)
    b = query.reshape(len(query), -1).astype(np.int64)
    sad = np.array([np.abs(b - row).sum(axis=1) for row in a], dtype=np.int64).reshape(len(a), len(b))
    return sad.astype(np.float32) / np.float32(len(db))


def enhance_contrast(d: np.ndarray, *, R: int = 10) -> np.ndarray:
    """Local contrast enhancement over database windows of R + 1 rows, then minus the global minimum.

    Mean and sample standard deviation are accumulated in float32, row by row in increasing
    order, as Octave does for single arrays.

    Parameters
    ----------
    d : ndarray of float32, shape (n, m)

    Returns
    -------
    ndarray of float32, shape (n, m)
    """
    n, m = d.shape
    half = R // 2
    out = np.empty_like(d)
    for i in range(n):
        rows = range(max(0, i - half), min(n - 1, i + half) + 1)
        count = np.float32(len(rows))
        total = np.zeros(m, np.float32)
        for r in rows:
            total = total + d[r]
        mean = total / count
        squares = np.zeros(m, np.float32)
        for r in rows:
            deviation = d[r] - mean
            squares = squares + deviation * deviation
        with np.errstate(divide="ignore", invalid="ignore"):
            std = np.sqrt(squares / (count - np.float32(1)))
            out[i] = (d[i] - mean) / std
    if np.all(np.isnan(out)):
        return out
    return out - np.float32(np.nanmin(out))


def velocity_offsets(*, ds: int, vmin: float, vmax: float) -> np.ndarray:
    """Row offsets ``floor(k * v)`` of each trajectory: shape (velocities, ds + 1), int64.

    Velocities are ``(vmin*ds : vmax*ds) / ds`` with Matlab's colon (step 1).
    """
    low, high = vmin * ds, vmax * ds
    count = math.floor(high - low + 1e-10) + 1
    velocities = (low + np.arange(count)) / ds
    return np.floor(np.arange(ds + 1)[None, :] * velocities[:, None]).astype(np.int64)


def sequence_search(
    dd: np.ndarray,
    *,
    ds: int = 10,
    vmin: float = 0.8,
    vmax: float = 1.2,
    Rwindow: int = 10,
    velocity_corrected: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """OpenSeqSLAM's sequence search over an enhanced difference matrix.

    Parameters
    ----------
    dd : ndarray of float32, shape (n, m)
    ds : sequence length (odd values are rounded up to even, as in the original).

    Returns
    -------
    matched : ndarray of int64, shape (m,), -1 where unmatched.
    ratio : ndarray of float64, shape (m,), NaN where unmatched.
    """
    ds = ds + ds % 2
    half = ds // 2
    n, m = dd.shape
    offsets = velocity_offsets(ds=ds, vmin=vmin, vmax=vmax)
    padded = np.vstack([dd, np.full((1, m), np.inf, np.float32)])
    starts = np.arange(n + 1)
    matched = np.full(m, -1, np.int64)
    ratio = np.full(m, np.nan)
    for q in range(half, m - half):
        per_velocity = np.empty((len(offsets), n + 1), np.float32)
        for v, offset in enumerate(offsets):
            total = np.zeros(n + 1, np.float32)
            for k in range(ds + 1):
                total = total + padded[np.minimum(starts + offset[k], n), q - half + k]
            per_velocity[v] = total
        score = np.fmin.reduce(per_velocity, axis=0)
        if np.all(np.isnan(score)):
            continue
        best_start = int(np.nanargmin(score))
        best = score[best_start]
        outside = np.abs(starts - best_start) > Rwindow // 2
        if not outside.any() or np.all(np.isnan(score[outside])):
            continue
        second = np.float64(np.nanmin(score[outside]))
        # The original keeps scores in a double array, so the ratio is a double quotient.
        with np.errstate(divide="ignore", invalid="ignore"):
            value = np.float64(best) / second
        if np.isnan(value):
            continue
        if np.isinf(second):
            value = NO_ALTERNATIVE_RATIO
        if velocity_corrected:
            velocity = int(np.nanargmin(per_velocity[:, best_start]))
            position = best_start + int(offsets[velocity, half])
        else:
            position = best_start + half
        matched[q] = min(position, n - 1)
        ratio[q] = float(value)
    return matched, ratio
