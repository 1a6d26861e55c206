"""Conditions of query frames, for breakdowns of a method's results: where does it fail?

- *near-black*: the frame's mean grey level is below :data:`NEAR_BLACK_MEAN` (tunnels, night, a
  fade from black);
- *stationary*: the frame differs from the previous or the next query frame by a mean absolute
  grey difference below :data:`STATIONARY_DIFFERENCE` (the camera stood still: a station stop, where
  many frames show the same view);
- *segment*: the query's place along the traversal, the queries cut into :data:`SEGMENTS` runs
  of equal length in their order.
"""

from __future__ import annotations

import numpy as np

#: Mean grey level (0..255) below which a frame counts as near-black.
NEAR_BLACK_MEAN = 16.0
#: Mean absolute grey difference to a neighbouring frame below which the camera counts as still.
STATIONARY_DIFFERENCE = 2.0
#: Segments the queries are cut into for per-segment figures.
SEGMENTS = 10


def query_conditions(images: np.ndarray) -> dict[str, np.ndarray]:
    """Conditions of each frame of a traversal.

    Parameters
    ----------
    images : ndarray of uint8, shape (m, H, W), in traversal order.

    Returns
    -------
    ``near_black`` and ``stationary``: bool arrays of shape (m,); ``segment``: int64 (m,), 0-based.
    """
    m = len(images)
    pixels = images.reshape(m, -1).astype(np.float32)
    near_black = pixels.mean(axis=1) < NEAR_BLACK_MEAN if m else np.zeros(0, bool)
    step = np.abs(np.diff(pixels, axis=0)).mean(axis=1) < STATIONARY_DIFFERENCE if m > 1 else np.zeros(0, bool)
    stationary = np.zeros(m, dtype=bool)
    stationary[1:] |= step
    stationary[:-1] |= step
    segment = (np.arange(m, dtype=np.int64) * SEGMENTS) // max(m, 1)
    return {"near_black": near_black, "stationary": stationary, "segment": segment}
