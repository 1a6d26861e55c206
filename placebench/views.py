"""Viewpoint variants of an evaluation case: the full images and the paper's crop-shift test.

``crop48-sS`` crops both sides to 48 columns: the database keeps columns 8..55 (0-based, the
original's 9..56 in 1-based Matlab terms) and the query's crop is shifted right by S pixels
(S = 0, 1, 2, 4, 6: Fig. 6 of Suenderhauf et al. 2013). Every adapter is run on every view.

``offset40`` is the protocol of Lowry and Andreasson (2018) as used by Garforth and Webb (2020):
database and query crops offset from one another by 40% of the image width. Both crops are
``W - round(0.4 W)`` wide; the database keeps the left part, the query the right part
(38 columns from a 64-column thumbnail, offset by 26).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CROP_WIDTH = 48
CROP_LEFT = 8
CROP_SHIFTS = (0, 1, 2, 4, 6)
FULL = "full"
CROP_VIEWS = tuple(f"crop48-s{shift}" for shift in CROP_SHIFTS)
OFFSET40 = "offset40"
OFFSET_FRACTION = 0.4
VIEWS = (FULL, *CROP_VIEWS, OFFSET40)


@dataclass(frozen=True)
class View:
    """Column windows ``[left, right)`` applied to database and query images (None = uncropped)."""

    name: str
    db_columns: tuple[int, int] | None
    query_columns: tuple[int, int] | None
    shift: int | None


def view(name: str, *, width: int = 64) -> View:
    """The :class:`View` called ``name`` (one of :data:`VIEWS`) for images ``width`` columns wide."""
    if name == FULL:
        return View(FULL, None, None, None)
    if name == OFFSET40:
        offset = int(round(OFFSET_FRACTION * width))
        return View(OFFSET40, (0, width - offset), (offset, width), offset)
    if name not in CROP_VIEWS:
        raise KeyError(f"unknown view {name!r}; known: {', '.join(VIEWS)}")
    shift = int(name.removeprefix("crop48-s"))
    db = (CROP_LEFT, CROP_LEFT + CROP_WIDTH)
    return View(name, db, (db[0] + shift, db[1] + shift), shift)


def _crop(images: np.ndarray, columns: tuple[int, int] | None, side: str) -> np.ndarray:
    if columns is None:
        return images
    left, right = columns
    if right > images.shape[2]:
        raise ValueError(f"{side} crop columns {left}..{right - 1} exceed the image width {images.shape[2]}")
    return images[:, :, left:right]


def apply_view(db: np.ndarray, query: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Crop database and query images for view ``name``.

    Parameters
    ----------
    db, query : ndarray of uint8, shape (N, H, W)

    Returns
    -------
    (db, query) views of the inputs (no copy), shapes (N, H, W') with W' = 48 for crop views.
    """
    spec = view(name, width=db.shape[2])
    return _crop(db, spec.db_columns, "database"), _crop(query, spec.query_columns, "query")
