"""Distances between descriptor blocks, for the compare stage of descriptor adapters.

Each function takes a block of database descriptors and a block of query descriptors, float
(b, D) and (q, D), and returns float32 (b, q), rows database, columns query, lower is more
similar. They are computed with one matrix product per block; the value of a pair depends on
its two rows alone, up to float32 rounding.
"""

from __future__ import annotations

import numpy as np


def _blocks(db: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    db, query = np.asarray(db), np.asarray(query)
    if db.ndim != 2 or query.ndim != 2 or db.shape[1] != query.shape[1]:
        raise ValueError(f"descriptor blocks must be (b, D) and (q, D) with the same D, got {db.shape} and {query.shape}")
    return db.astype(np.float32, copy=False), query.astype(np.float32, copy=False)


def squared_euclidean(db: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances ``|a - b|^2``, float32 (b, q), from ``|a|^2 + |b|^2 - 2 a.b``
    (negative rounding clipped to 0)."""
    db, query = _blocks(db, query)
    out = db @ query.T
    out *= -2.0
    out += np.einsum("ij,ij->i", db, db)[:, None]
    out += np.einsum("ij,ij->i", query, query)[None, :]
    np.maximum(out, 0.0, out=out)
    return out

