"""Views of an evaluation case: column windows of the database and query images, declared as data.

A benchmark definition names its views under ``views`` and groups them under ``view_sets``; every
case of a protocol is matched on the full images and on every view of the protocol's sets. A
definition that declares none gets the default views below, in this order.

A view gives each side a column window, in pixels or as fractions of the width::

    views:
      crop96-s4: {db: [16, 112], query: [20, 116]}        # columns 16..111 and 20..115
      right60: {db: {fraction: [0, 0.6]}, query: {fraction: [0.4, 1]}}
      offset30: {offset: 0.3}                             # Lowry and Andreasson's offset crops
    view_sets:
      viewpoint: [crop96-s0, crop96-s4, crop96-s8, offset40]

A side without a window is uncropped; ``{fraction: [a, b]}`` keeps columns ``round(a W)`` to
``round(b W) - 1`` of images ``W`` columns wide.

The default views are the paper's crop-shift test and the 40 % offset. ``crop48-sS`` crops both
sides to 48 columns: the database keeps columns 8..55 (0-based, the original's 9..56 in 1-based
Matlab terms) and the query's crop is shifted right by S pixels (S = 0, 1, 2, 4, 6: Fig. 6 of
Suenderhauf et al. 2013). ``offset40`` is the protocol of Lowry and Andreasson (2018) as used by
Garforth and Webb (2020): database and query crops offset from one another by 40% of the image
width. Both crops are ``W - round(0.4 W)`` wide; the database keeps the left part, the query the
right part (38 columns from a 64-column thumbnail, offset by 26).

The set named :data:`VIEWPOINT` is the viewpoint test: every ranked protocol includes it. Its views
whose two windows have the same width are its crop-shift series (the leaderboard's ``R@1 crop sS``
columns, S = the query window's shift); its offset view is the Lowry and Andreasson protocol's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

FULL = "full"
#: The view set of the viewpoint test, which every ranked protocol includes.
VIEWPOINT = "viewpoint"


@dataclass(frozen=True)
class View:
    """Column windows ``[left, right)`` applied to database and query images (None = uncropped).

    ``shift`` is how far right the query window starts from the database window (None for the full
    images); ``offset`` is True for an offset view (``{offset: f}``).
    """

    name: str
    db_columns: tuple[int, int] | None
    query_columns: tuple[int, int] | None
    shift: int | None
    offset: bool = False

    @property
    def is_crop_shift(self) -> bool:
        """Both sides cropped to the same width, not an offset view: a step of a crop-shift series."""
        return (not self.offset and self.db_columns is not None and self.query_columns is not None
                and self.db_columns[1] - self.db_columns[0] == self.query_columns[1] - self.query_columns[0])


@dataclass(frozen=True)
class Window:
    """One side's columns: ``pixels`` (left, right) or ``fraction`` (a, b) of the width."""

    pixels: tuple[int, int] | None = None
    fraction: tuple[float, float] | None = None

    def columns(self, width: int) -> tuple[int, int]:
        if self.pixels is not None:
            return self.pixels
        return int(round(self.fraction[0] * width)), int(round(self.fraction[1] * width))


@dataclass(frozen=True)
class ViewSpec:
    """A view as a definition declares it, resolved against a frame width by :meth:`at`."""

    name: str
    db: Window | None = None
    query: Window | None = None
    offset: float | None = None

    def at(self, width: int) -> View:
        """The :class:`View` for images ``width`` columns wide."""
        if self.offset is not None:
            shift = int(round(self.offset * width))
            return View(self.name, (0, width - shift), (shift, width), shift, offset=True)
        db = None if self.db is None else self.db.columns(width)
        query = None if self.query is None else self.query.columns(width)
        shift = None if db is None and query is None else (query or (0, width))[0] - (db or (0, width))[0]
        return View(self.name, db, query, shift)


CROP_WIDTH = 48
CROP_LEFT = 8
CROP_SHIFTS = (0, 1, 2, 4, 6)
OFFSET_FRACTION = 0.4


def _crop48(shift: int) -> ViewSpec:
    left = CROP_LEFT
    return ViewSpec(f"crop48-s{shift}", db=Window(pixels=(left, left + CROP_WIDTH)),
                    query=Window(pixels=(left + shift, left + shift + CROP_WIDTH)))


#: The views every definition knows, by name.
DEFAULT_VIEWS: dict[str, ViewSpec] = {
    FULL: ViewSpec(FULL),
    **{spec.name: spec for spec in map(_crop48, CROP_SHIFTS)},
    "offset40": ViewSpec("offset40", offset=OFFSET_FRACTION),
}
#: The view sets of a definition that declares none.
DEFAULT_VIEW_SETS: dict[str, tuple[str, ...]] = {
    VIEWPOINT: (*(f"crop48-s{shift}" for shift in CROP_SHIFTS), "offset40"),
}


def views_of_sets(sets: Mapping[str, Sequence[str]], names: Sequence[str]) -> tuple[str, ...]:
    """``full`` then every view of the named sets, in set order, each once."""
    return tuple(dict.fromkeys([FULL, *(view for name in names for view in sets[name])]))


def parse_views(raw: Mapping[str, Mapping] | None) -> dict[str, ViewSpec]:
    """The default views and those of a definition's ``views`` section (already schema-checked)."""
    found = dict(DEFAULT_VIEWS)
    for name, spec in (raw or {}).items():
        found[name] = ViewSpec(name, db=_window(spec.get("db")), query=_window(spec.get("query")),
                               offset=spec.get("offset"))
    return found


def _window(raw) -> Window | None:
    if raw is None:
        return None
    if isinstance(raw, Mapping):
        return Window(fraction=(float(raw["fraction"][0]), float(raw["fraction"][1])))
    return Window(pixels=(int(raw[0]), int(raw[1])))


def misfit(view: View, *, width: int) -> str | None:
    """Why ``view`` does not fit images ``width`` columns wide; None if it does."""
    for side, columns in (("database", view.db_columns), ("query", view.query_columns)):
        if columns is None:
            continue
        if columns[1] - columns[0] < 1:
            return f"view {view.name!r}: its {side} crop takes columns {columns[0]}..{columns[1] - 1}: no column at all"
        if columns[0] < 0 or columns[1] > width:
            return (f"frames.width {width} is too narrow for view {view.name!r}: its {side} crop takes columns "
                    f"{columns[0]}..{columns[1] - 1}")
    return None


DEFAULT_NAMES = views_of_sets(DEFAULT_VIEW_SETS, list(DEFAULT_VIEW_SETS))
#: The default views in order (those of a definition that declares none): full, crop48-s0..s6, offset40.
VIEWS = DEFAULT_NAMES
CROP_VIEWS = DEFAULT_VIEW_SETS[VIEWPOINT][:-1]
OFFSET40 = "offset40"


def view(name: str | View, *, width: int = 64, known: Mapping[str, ViewSpec] = DEFAULT_VIEWS) -> View:
    """The :class:`View` called ``name`` (one of ``known``) for images ``width`` columns wide; a
    :class:`View` is returned as it is."""
    if isinstance(name, View):
        return name
    if name not in known:
        raise KeyError(f"unknown view {name!r}; known: {', '.join(known)}")
    return known[name].at(width)


def view_name(spec: str | View) -> str:
    """The name of a view given as a :class:`View` or by name."""
    return spec.name if isinstance(spec, View) else spec


def _crop(images: np.ndarray, columns: tuple[int, int] | None, side: str) -> np.ndarray:
    if columns is None:
        return images
    left, right = columns
    if right > images.shape[2]:
        raise ValueError(f"{side} crop columns {left}..{right - 1} exceed the image width {images.shape[2]}")
    return images[:, :, left:right]


def apply_view(db: np.ndarray, query: np.ndarray, name: str | View) -> tuple[np.ndarray, np.ndarray]:
    """Crop database and query images for view ``name`` (a :class:`View`, or a default view's name).

    Parameters
    ----------
    db, query : ndarray of uint8, shape (N, H, W)

    Returns
    -------
    (db, query) views of the inputs (no copy), shapes (N, H, W') with W' the windows' widths.
    """
    spec = view(name, width=db.shape[2])
    return _crop(db, spec.db_columns, "database"), _crop(query, spec.query_columns, "query")
