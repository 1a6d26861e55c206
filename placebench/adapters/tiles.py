"""Tiles: a descriptor adapter's quadratic work on a case, one block of database frames against
one block of query frames at a time.

A case with ``n_db`` database and ``n_query`` query frames is cut into row blocks and column
blocks of ``size`` frames (:class:`TilePlan`). A tile holds the distances (the adapter's
*compare* stage on its features, :class:`~placebench.adapters.DescriptorAdapter`) of one row
block against one column block for every view, float32 of shape ``(views, rows, columns)``. A
tile is computed on its own (a separate job, from the features the describe job wrote); the
match step then reads the tiles a column strip at a time, by the adapter's declared search:

- :class:`~placebench.adapters.NearestSearch`: the nearest database frame of each query column;
- :class:`~placebench.adapters.SequenceSearch` (SeqSLAM, ``seq(...)``): local contrast
  enhancement of every row from the rows ``R/2`` above and below it (read across tile borders),
  the global minimum (combined from every tile's minimum), then the sequence search of each
  column strip with the ``ds/2`` query columns on either side (read from the neighbouring strips).

Every step works on exact blocks of what the whole-matrix computation does, so the matches do not
depend on the tile size. A case matched from its features without tile jobs is not held whole
either: an adapter with the nearest search compares the database against a strip of queries at a
time and searches it (:func:`nearest_features`). Adapters that only implement ``match()`` cannot
be tiled and run as one job.
A descriptor adapter is tiled on the contract that a frame's features depend on its image alone
and the distance of a pair on that pair alone.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from placebench.adapters import (
    RANKING_DEPTH, DescriptorAdapter, Matches, Matcher, NearestSearch, SequenceSearch, nearest_matches,
)
from placebench.adapters.seqslam.search import SequenceParams
from placebench.atomic import atomic_path, write_json
from placebench.errors import InputError
from placebench.adapters.validation import (
    check_distance_matrix, check_features, check_reproducible, guard, read_only,
)
from placebench.protocols.views import View, apply_view, view_name

#: A tile whose output path equals this variable's value fails (to test failure handling).
FAIL_ENV = "PLACEBENCH_FAIL_TILE"


# -- the plan --------------------------------------------------------------------------------------


def blocks(n: int, size: int) -> list[tuple[int, int]]:
    """``0..n`` cut into consecutive ranges ``(start, stop)`` of ``size`` (the last one shorter)."""
    if size < 1:
        raise ValueError(f"tile size must be a positive integer, got {size}")
    return [(start, min(start + size, n)) for start in range(0, n, size)]


@dataclass(frozen=True)
class TilePlan:
    """How a case with ``n_db`` database and ``n_query`` query frames is cut into tiles."""

    n_db: int
    n_query: int
    size: int

    @property
    def rows(self) -> list[tuple[int, int]]:
        """Database ranges of the row blocks."""
        return blocks(self.n_db, self.size)

    @property
    def columns(self) -> list[tuple[int, int]]:
        """Query ranges of the column blocks."""
        return blocks(self.n_query, self.size)

    @property
    def tiles(self) -> list[tuple[int, int]]:
        """Every tile as (row block, column block), row-major."""
        return [(r, c) for r in range(len(self.rows)) for c in range(len(self.columns))]


def plan_tiles(n_db: int, n_query: int, *, size: int) -> TilePlan:
    return TilePlan(int(n_db), int(n_query), int(size))


def frame_count(path: str | Path) -> int:
    """Number of frames in a frame table, from its Parquet footer."""
    try:
        return pq.ParquetFile(path).metadata.num_rows
    except (OSError, ValueError) as exc:
        raise InputError(path, f"not a readable frame table ({exc})") from exc


def write_tile_plan(db: str | Path, query: str | Path, *, size: int, out: str | Path) -> None:
    """The tile plan of the case whose frame tables are ``db`` and ``query``, as JSON."""
    plan = plan_tiles(frame_count(db), frame_count(query), size=size)
    write_json({"n_db": plan.n_db, "n_query": plan.n_query, "size": plan.size}, out)


def read_tile_plan(path: str | Path) -> TilePlan:
    try:
        fields = json.loads(Path(path).read_text())
        return plan_tiles(fields["n_db"], fields["n_query"], size=fields["size"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(path, f"not a tile plan ({exc})") from exc


def read_case_plan(path: str | Path, *, db: str | Path, n_db: int, query: str | Path, n_query: int) -> TilePlan:
    """The tile plan at ``path``, checked against the frame counts of the case's tables."""
    plan = read_tile_plan(path)
    for table, count, expected in ((db, n_db, plan.n_db), (query, n_query, plan.n_query)):
        if count != expected:
            raise InputError(table, f"has {count} frames, the tile plan {path} was made for {expected}")
    return plan


def tile_name(row: int, col: int) -> str:
    return f"r{row}-c{col}"


def tile_files(directory: str | Path, plan: TilePlan) -> dict[tuple[int, int], str]:
    """The tile files of a (case, adapter) in ``directory``, in the plan's (row-major) order."""
    return {(r, c): f"{directory}/{tile_name(r, c)}.npy" for r, c in plan.tiles}


# -- how an adapter is tiled -----------------------------------------------------------------------


def is_tiled(adapter: Matcher) -> bool:
    """True for an adapter that declares its stages (a :class:`DescriptorAdapter`); a matcher
    that only implements ``match()`` runs as one job on the whole case."""
    return isinstance(adapter, DescriptorAdapter)


def _descriptor_adapter(adapter: Matcher) -> DescriptorAdapter:
    if not is_tiled(adapter):
        raise TypeError(f"{type(adapter).__name__} only implements match() and cannot be tiled")
    return adapter


# -- tiles -----------------------------------------------------------------------------------------


def compute_tile(adapter: Matcher, db: np.ndarray, query: np.ndarray, *, plan: TilePlan, row: int, col: int,
                 views: Sequence[str | View], label: str | None = None, case: str | None = None) -> np.ndarray:
    """One tile: row block ``row`` of ``db`` against column block ``col`` of ``query``, every view,
    from the images (each block described here; :func:`compare_tile` starts from features).

    Parameters
    ----------
    db : ndarray of uint8, shape (n_db, H, W), the whole case's database images.
    query : ndarray of uint8, shape (n_query, H, W)

    Returns
    -------
    ndarray of float32, shape (len(views), rows, columns)
    """
    adapter = _descriptor_adapter(adapter)
    if (len(db), len(query)) != (plan.n_db, plan.n_query):
        raise ValueError(f"the plan is for {plan.n_db} x {plan.n_query} frames, got {len(db)} x {len(query)}")
    (a, b), (c, d) = plan.rows[row], plan.columns[col]
    db_block, query_block = read_only(db[a:b]), read_only(query[c:d])
    features = {}
    for spec in views:
        name = view_name(spec)
        db_view, query_view = apply_view(db_block, query_block, spec)
        if view_not_possible(adapter, db_view, query_view):
            features[name] = None
            continue
        with guard(label or adapter.name, case=case, view=name):
            features[name] = (describe_images(adapter, db_view), describe_images(adapter, query_view))
    return compare_tile(adapter, features, plan=plan, row=row, col=col, label=label, case=case)


def describe_case(adapter: Matcher, db: np.ndarray, query: np.ndarray, *, views: Sequence[str | View],
                  label: str | None = None, case: str | None = None) -> dict[str, tuple[np.ndarray, np.ndarray] | None]:
    """The features of a whole case, once per view: view -> (database features, query features),
    None for a view the adapter cannot match."""
    adapter = _descriptor_adapter(adapter)
    features = {}
    db, query = read_only(db), read_only(query)
    for spec in views:
        name = view_name(spec)
        db_view, query_view = apply_view(db, query, spec)
        if view_not_possible(adapter, db_view, query_view):
            features[name] = None
            continue
        with guard(label or adapter.name, case=case, view=name):
            features[name] = (describe_images(adapter, db_view), describe_images(adapter, query_view))
    return features


def describe_images(adapter: DescriptorAdapter, images: np.ndarray) -> np.ndarray:
    """The adapter's features of ``images`` (uint8 (N, H, W)), checked
    (:func:`~placebench.adapters.validation.check_features`) and read-only."""
    return read_only(check_features(adapter.describe(read_only(images)), n_images=len(images)))


def compare_tile(adapter: Matcher, features: Mapping[str, tuple[np.ndarray, np.ndarray] | None], *, plan: TilePlan,
                 row: int, col: int, label: str | None = None, case: str | None = None) -> np.ndarray:
    """One tile from features: ``features`` maps each view, in order, to the (database rows of
    the row block, query rows of the column block) of the adapter's features, or to None for a
    view the adapter cannot match (its distances are NaN, never read).

    Every distance block the adapter's compare returns is checked
    (:func:`~placebench.adapters.validation.check_distance_matrix`, :func:`~placebench.adapters.validation.check_reproducible`);
    a failure is an :class:`~placebench.adapters.validation.AdapterError` naming ``label`` (default: the
    adapter's name), ``case`` and the view.

    Returns
    -------
    ndarray of float32, shape (len(features), rows, columns)
    """
    adapter = _descriptor_adapter(adapter)
    with guard(label or adapter.name, case=case):
        adapter.check_parameters()
    (a, b), (c, d) = plan.rows[row], plan.columns[col]
    out = np.empty((len(features), b - a, d - c), np.float32)
    compare = partial(adapter.compare, n_db=plan.n_db)
    for k, (name, pair) in enumerate(features.items()):
        if pair is None:
            out[k] = np.nan
            continue
        db_features, query_features = pair
        if (len(db_features), len(query_features)) != (b - a, d - c):
            raise ValueError(f"tile {tile_name(row, col)} needs {b - a} x {d - c} feature rows, "
                             f"got {len(db_features)} x {len(query_features)} for view {name}")
        with guard(label or adapter.name, case=case, view=name):
            db_features, query_features = read_only(db_features), read_only(query_features)
            distances = check_distance_matrix(compare(db_features, query_features), n_db=b - a, n_query=d - c)
            check_reproducible(compare, db_features, query_features, distances)
            out[k] = distances
    return out


def view_cannot_match(adapter: Matcher, name: str | View, *, width: int, height: int) -> str | None:
    """Why ``adapter`` cannot match view ``name`` of frames ``width`` x ``height``, seen as the
    input it declares (:class:`~placebench.adapters.Input`); None if it can."""
    from placebench.adapters.features import input_columns
    from placebench.protocols.views import view

    input_width, input_height = adapter.input.size((width, height))
    spec = view(name, width=width)
    for columns in (spec.db_columns, spec.query_columns):
        cut = input_columns(columns, width=width, input_width=input_width)
        reason = adapter.cannot_match(input_width if cut is None else cut[1] - cut[0], input_height)
        if reason:
            return reason
    return None


def view_not_possible(adapter: Matcher, db: np.ndarray, query: np.ndarray) -> str | None:
    """Why ``adapter`` cannot match the images of a view (shapes (N, H, W)); None if it can."""
    return adapter.cannot_match(db.shape[2], db.shape[1]) or adapter.cannot_match(query.shape[2], query.shape[1])


def write_tile(tile: np.ndarray, path: str | Path) -> None:
    """Write a tile as ``.npy`` atomically; the path in ``PLACEBENCH_FAIL_TILE`` fails instead."""
    if os.environ.get(FAIL_ENV) and os.environ[FAIL_ENV] == str(path):
        raise RuntimeError(f"{path}: failure injected by {FAIL_ENV}")
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.save(handle, np.ascontiguousarray(tile, dtype=np.float32), allow_pickle=False)


def read_tile(path: str | Path, *, shape: tuple[int, int, int]) -> np.ndarray:
    """A tile file, memory-mapped, checked to be float32 of ``shape``."""
    try:
        tile = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(path, f"not a tile ({exc})") from exc
    if tile.dtype != np.float32 or tile.shape != shape:
        raise InputError(path, f"tile is {tile.dtype} {tile.shape}, the plan expects float32 {shape}")
    return tile


# -- reading blocks across tiles -------------------------------------------------------------------


class TileGrid:
    """Every tile of a case, to read any rectangle of the distance matrix of one view.

    ``tiles`` maps (row block, column block) to an array of shape (views, rows, columns): a
    memory-mapped tile file or an array in memory.
    """

    def __init__(self, plan: TilePlan, tiles: Mapping[tuple[int, int], np.ndarray]):
        missing = [t for t in plan.tiles if t not in tiles]
        if missing:
            raise ValueError(f"tiles {', '.join(tile_name(*t) for t in missing[:5])} are missing")
        self.plan = plan
        self.tiles = tiles

    @classmethod
    def from_files(cls, plan: TilePlan, paths: Mapping[tuple[int, int], str | Path], *, views: int) -> "TileGrid":
        tiles = {}
        for (r, c), path in paths.items():
            (a, b), (cc, d) = plan.rows[r], plan.columns[c]
            tiles[(r, c)] = read_tile(path, shape=(views, b - a, d - cc))
        return cls(plan, tiles)

    def block(self, view: int, *, rows: tuple[int, int], columns: tuple[int, int]) -> np.ndarray:
        """Rows ``rows[0]..rows[1]-1`` and columns ``columns[0]..columns[1]-1`` of view ``view``.

        Returns
        -------
        ndarray of float32, shape (rows, columns), C-contiguous (a new array).
        """
        (top, bottom), (left, right) = rows, columns
        out = np.empty((bottom - top, right - left), np.float32)
        for r, (a, b) in enumerate(self.plan.rows):
            if b <= top or a >= bottom:
                continue
            for c, (cc, d) in enumerate(self.plan.columns):
                if d <= left or cc >= right:
                    continue
                r0, r1, c0, c1 = max(a, top), min(b, bottom), max(cc, left), min(d, right)
                out[r0 - top : r1 - top, c0 - left : c1 - left] = self.tiles[(r, c)][view, r0 - a : r1 - a, c0 - cc : c1 - cc]
        return out


# -- matching from tiles ---------------------------------------------------------------------------


def match_tiles(adapter: Matcher, grid: TileGrid, *, view: int) -> Matches:
    """Matches of ``adapter`` for one view from the tiles, a column strip at a time, by its search."""
    search = _descriptor_adapter(adapter).search
    if isinstance(search, SequenceSearch):
        return _sequence_matches(grid, view=view, params=search.params)
    return _nearest_matches(grid, view=view)


def _nearest_matches(grid: TileGrid, *, view: int) -> Matches:
    plan = grid.plan
    matched = np.full(plan.n_query, -1, np.int64)
    score = np.full(plan.n_query, np.nan)
    if plan.n_db == 0:
        return Matches(matched, score)
    ranking = np.full((plan.n_query, min(RANKING_DEPTH, plan.n_db)), -1, np.int64)
    for c, d in plan.columns:
        found = nearest_matches(grid.block(view, rows=(0, plan.n_db), columns=(c, d)))
        matched[c:d], score[c:d], ranking[c:d] = found.matched_db_index, found.score, found.ranking
    return Matches(matched, score, ranking=ranking)


def _sequence_matches(grid: TileGrid, *, view: int, params: SequenceParams) -> Matches:
    """Contrast enhancement, global minimum and sequence search, as ``run_sequence_search`` does
    on the whole matrix, one column strip at a time."""
    from placebench.adapters.seqslam import effective_ds, search_block, subtract_minimum

    plan = grid.plan
    ds = effective_ds(params.ds)
    matched = np.full(plan.n_query, -1, np.int64)
    ratio = np.full(plan.n_query, np.nan)
    if plan.n_db == 0:
        return Matches(matched, ratio)
    minimum = _enhanced_minimum(grid, view=view, R=params.R) if params.contrast_enhancement else None
    for c, d in plan.columns:
        # the search of queries c..d-1 reads ds/2 query columns on either side
        left, right = max(0, c - ds // 2), min(plan.n_query, d + ds // 2)
        if params.contrast_enhancement:
            dd, _ = _enhanced_strip(grid, view=view, columns=(left, right), R=params.R)
            subtract_minimum(dd, minimum, out=dd)
        else:
            dd = grid.block(view, rows=(0, plan.n_db), columns=(left, right))
        matched[c:d], ratio[c:d] = search_block(
            dd, queries=(c, d), first_column=left, n_queries=plan.n_query, ds=ds, vmin=params.vmin,
            vmax=params.vmax, Rwindow=params.Rwindow, velocity_corrected=params.velocity_corrected_match,
        )
    return Matches(matched, ratio)


def _enhanced_strip(grid: TileGrid, *, view: int, columns: tuple[int, int], R: int) -> tuple[np.ndarray, float]:
    """All database rows of ``columns``, contrast-enhanced (minimum not yet subtracted), a row
    block at a time from the block and R/2 rows of the blocks above and below it.

    Returns
    -------
    (ndarray of float32, shape (n_db, columns), the strip's minimum, NaN ignored)
    """
    from placebench.adapters.seqslam import combine_minima, enhance_rows

    n = grid.plan.n_db
    out = np.empty((n, columns[1] - columns[0]), np.float32)
    minima = []
    for a, b in grid.plan.rows:
        top, bottom = max(0, a - R // 2), min(n, b + R // 2)
        rows = grid.block(view, rows=(top, bottom), columns=columns)
        _, low = enhance_rows(rows, rows=(a, b), first_row=top, n_rows=n, R=R, out=out[a:b])
        minima.append(low)
    return out, combine_minima(minima)


def _enhanced_minimum(grid: TileGrid, *, view: int, R: int) -> float:
    """The minimum of the whole enhanced matrix (NaN ignored), from every column strip's."""
    from placebench.adapters.seqslam import combine_minima

    return combine_minima([_enhanced_strip(grid, view=view, columns=columns, R=R)[1]
                           for columns in grid.plan.columns])


# -- whole cases -----------------------------------------------------------------------------------


def match_case(adapter: Matcher, db: np.ndarray | None, query: np.ndarray | None, *, plan: TilePlan,
               views: Sequence[str | View], tiles: Mapping[tuple[int, int], str | Path] | None = None,
               skip: Sequence[str] = (), label: str | None = None, case: str | None = None) -> dict[str, Matches]:
    """Matches of a tiled adapter for every view, from tile files or from tiles computed here.

    Parameters
    ----------
    db, query : ndarray of uint8, shapes (n_db, H, W) and (n_query, H, W); only read when
        ``tiles`` is None (every tile is then computed in memory).
    tiles : (row block, column block) -> tile file, for every tile of ``plan``.
    skip : views not to match (the adapter cannot match their images).
    label, case : name the adapter and the case in an :class:`~placebench.adapters.validation.AdapterError`.

    Returns
    -------
    view name -> Matches with ``plan.n_query`` entries, for every view not skipped.
    """
    if tiles is None:
        features = describe_case(adapter, db, query, views=views, label=label, case=case)
        arrays = {}
        for r, c in plan.tiles:
            (a, b), (cc, d) = plan.rows[r], plan.columns[c]
            blocks_of = {name: None if pair is None else (pair[0][a:b], pair[1][cc:d]) for name, pair in features.items()}
            arrays[(r, c)] = compare_tile(adapter, blocks_of, plan=plan, row=r, col=c, label=label, case=case)
        grid = TileGrid(plan, arrays)
    else:
        grid = TileGrid.from_files(plan, tiles, views=len(views))
    return {name: match_tiles(adapter, grid, view=k) for k, name in enumerate(map(view_name, views))
            if name not in skip}


def feature_blocks(features: Mapping[str, tuple], *, plan: TilePlan, row: int,
                   col: int) -> dict[str, tuple[np.ndarray, np.ndarray] | None]:
    """view -> (database rows of row block ``row``, query rows of column block ``col``) of the
    case's features (:func:`placebench.adapters.features.read_case_features`), None for a view not run."""
    from placebench.adapters.features import not_run_reason

    (a, b), (c, d) = plan.rows[row], plan.columns[col]
    return {name: None if not_run_reason(pair) else (pair[0].block(a, b), pair[1].block(c, d))
            for name, pair in features.items()}


def case_features(*, features: tuple[str | Path, str | Path], frames: tuple[str | Path, str | Path], width: int,
                  views: Sequence[str | View]) -> dict[str, tuple]:
    """The features a case's tiles read: the rows of the case's sides (their
    frame tables ``frames``, database and query) in the features folders of their traversals
    (``features``, database and query), for frames ``width`` columns wide."""
    from placebench.adapters.features import case_feature_files, read_case_features

    files = case_feature_files(*features, views=views, width=width)
    return read_case_features(files, db=frames[0], query=frames[1])


def match_case_features(adapter: Matcher, features: Mapping[str, tuple], *, plan: TilePlan,
                        views: Sequence[str | View], skip: Sequence[str] = (), label: str | None = None,
                        case: str | None = None) -> dict[str, Matches]:
    """Matches of a tiled adapter for every view not in ``skip``, from the case's features (a case
    whose match job needs no tile jobs).

    An adapter with the nearest search compares the whole database against a strip of queries
    at a time and searches that strip (:func:`nearest_features`), so the case's whole distance
    matrix is never held; the sequence search computes every tile here.
    """
    if isinstance(_descriptor_adapter(adapter).search, NearestSearch):
        return {name: nearest_features(adapter, features[name], plan=plan, label=label, case=case, view=name)
                for name in map(view_name, views) if name not in skip}
    arrays = {(r, c): compare_tile(adapter, feature_blocks(features, plan=plan, row=r, col=c), plan=plan, row=r,
                                   col=c, label=label, case=case)
              for r, c in plan.tiles}
    grid = TileGrid(plan, arrays)
    return {name: match_tiles(adapter, grid, view=k) for k, name in enumerate(map(view_name, views))
            if name not in skip}


#: Bytes of float32 distances, at most, of the strip :func:`nearest_features` holds at a time (unless
#: one query column is more): small enough for a CPU's cache, which makes its passes several times
#: faster than a strip in main memory (35,768 database rows: strips of about 117 queries).
STRIP_BYTES = 16 << 20


def nearest_features(adapter: Matcher, pair: tuple, *, plan: TilePlan, label: str | None = None,
                     case: str | None = None, view: str | None = None) -> Matches:
    """The nearest search of one view from its features (database, query), in strips of queries of
    equal widths, each of at most :data:`STRIP_BYTES` of distances: the matches the tiles give,
    without the tiles.

    Every strip the adapter's compare returns is checked as a tile is
    (:func:`~placebench.adapters.validation.check_distance_matrix`,
    :func:`~placebench.adapters.validation.check_reproducible`) and searched in float32, as a tile
    holds it. Peak memory: the features and one strip with its search.
    """
    from placebench.adapters.features import not_run_reason
    from placebench.adapters.seqslam.kernels import split_range

    adapter = _descriptor_adapter(adapter)
    if not_run_reason(pair):
        raise ValueError(f"view {view} has no features to match ({not_run_reason(pair)})")
    db_features, query_features = (read_only(side.rows) for side in pair)
    if (len(db_features), len(query_features)) != (plan.n_db, plan.n_query):
        raise ValueError(f"the case needs {plan.n_db} x {plan.n_query} feature rows, "
                         f"got {len(db_features)} x {len(query_features)} for view {view}")
    with guard(label or adapter.name, case=case):
        adapter.check_parameters()
    matched = np.full(plan.n_query, -1, np.int64)
    score = np.full(plan.n_query, np.nan)
    if plan.n_db == 0:
        return Matches(matched, score)
    ranking = np.empty((plan.n_query, min(RANKING_DEPTH, plan.n_db)), np.int64)
    compare = partial(adapter.compare, n_db=plan.n_db)
    columns = max(1, STRIP_BYTES // (4 * plan.n_db))
    for c, d in split_range(plan.n_query, -(-plan.n_query // columns)):
        with guard(label or adapter.name, case=case, view=view):
            query_block = query_features[c:d]
            distances = check_distance_matrix(compare(db_features, query_block), n_db=plan.n_db, n_query=d - c)
            check_reproducible(compare, db_features, query_block, distances)
        found = nearest_matches(distances.astype(np.float32, copy=False))
        del distances  # before the next strip is computed
        matched[c:d], score[c:d], ranking[c:d] = found.matched_db_index, found.score, found.ranking
    return Matches(matched, score, ranking=ranking)


def run_tile(adapter_spec: str, *, plan: str | Path, features: tuple[str | Path, str | Path],
             frames: tuple[str | Path, str | Path], width: int, row: int, col: int, views: Sequence[str | View],
             out: str | Path, case: str | None = None) -> None:
    """Compute one tile of a case for every view from its features and write it (the tile job).

    ``features`` are the features folders of the case's database and query traversals
    (:mod:`placebench.adapters.features`), ``frames`` the frame tables of its sides (they select the rows),
    ``width`` the width of its frames (it places the views' column windows).
    """
    from placebench.adapters.registry import make_adapter

    with guard(adapter_spec, case=case):
        adapter = make_adapter(adapter_spec)
    tile_plan = read_case_plan(plan, db=frames[0], n_db=frame_count(frames[0]), query=frames[1],
                               n_query=frame_count(frames[1]))
    found = case_features(features=features, frames=frames, width=width, views=views)
    tile = compare_tile(adapter, feature_blocks(found, plan=tile_plan, row=row, col=col), plan=tile_plan, row=row,
                        col=col, label=adapter_spec, case=case)
    write_tile(tile, out)
def view_argument(spec: View) -> str:
    """``--view`` text of a view: ``NAME:DBWINDOW:QUERYWINDOW`` (:func:`placebench.adapters.features.window_name`)."""
    from placebench.adapters.features import window_name

    return f"{spec.name}:{window_name(spec.db_columns)}:{window_name(spec.query_columns)}"


def parse_view_argument(text: str) -> View | None:
    """The :class:`View` of a :func:`view_argument` text ``NAME:DBWINDOW:QUERYWINDOW``; None for a
    bare name (a default view's); an :class:`InputError` naming ``text`` for bad windows."""
    from placebench.adapters.features import window_columns

    if ":" not in text:
        return None
    name, _, windows = text.partition(":")
    db, _, query = windows.partition(":")
    try:
        return View(name, window_columns(db), window_columns(query), None)
    except ValueError as exc:
        raise InputError(text, f"is not a view NAME:DBWINDOW:QUERYWINDOW ({exc})") from None
