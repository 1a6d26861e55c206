"""Ground truth: which database frames are correct matches for each query frame.

Ground truth is a set of (query, database) pairs of 0-based positions in the query and database
frame lists as given, stored sorted and unique, with its tolerance stated explicitly:

- ``kind="position"`` (:func:`by_position`): database frames within ``radius_m`` metres
  (Euclidean, inclusive) of the query frame in a local metric projection. Frames without a
  position never match, and how many there were is recorded in ``counts``.
- ``kind="frame_sync"`` (:func:`by_frame_sync`): database frames whose frame index is within
  ``+-tolerance_frames`` of the query's (as for Nordland, whose videos are time-synchronised).
- ``kind="pairs"`` (:func:`from_pairs`): given explicitly, e.g. converted from another format.

Beside the pairs it holds, per query, *the* correct match (``reference_db``: the frame-synchronised
counterpart, or the database frame nearest by position; -1 where there is none or the rule has
none, as for explicit pairs), which top-N-within-D counts from, and whether the query's truth is
known at all (``query_known``: False for a query without a position, inside a GPS gap). A query
whose truth is unknown has no pairs and no reference, and every metric leaves it out.

On disk (:func:`write_ground_truth`) it is Parquet with int64 columns ``query_pos`` and
``db_pos`` and JSON schema metadata (key ``placebench``) holding ``kind``, ``tolerance``,
``n_db``, ``n_query``, ``counts``, ``reference_db`` (a list, one entry per query) and
``unknown_queries`` (the positions of the queries whose truth is unknown).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from placebench.atomic import atomic_path
from placebench.data.frametable import numeric_column, read_parquet_table
from placebench.errors import InputError

METADATA_KEY = b"placebench"


@dataclass(frozen=True)
class GroundTruth:
    """True (query, database) pairs; arrays are canonicalised to sorted unique int64 pairs.

    Attributes
    ----------
    n_db, n_query : number of database and query frames.
    query_pos, db_pos : int64 (P,), pair ``i`` says database frame ``db_pos[i]`` is a correct
        match for query frame ``query_pos[i]``; sorted by query, then database position.
    kind : ``"position"``, ``"frame_sync"`` or ``"pairs"``.
    tolerance : the rule's parameters, e.g. ``{"radius_m": 10.0, ...}``.
    counts : facts about how it was built (pairs, queries with a match, frames without position).
    reference_db : int64 (n_query,), *the* correct match of each query (the frame-synchronised
        counterpart or the nearest database frame by position), -1 where there is none; it is
        one of the query's true matches. None (the default) means -1 for every query.
    query_known : bool (n_query,), False for a query whose truth is unknown (it then has no pairs
        and no reference); None (the default) means every query's truth is known.
    """

    n_db: int
    n_query: int
    query_pos: np.ndarray
    db_pos: np.ndarray
    kind: str
    tolerance: dict[str, Any]
    counts: dict[str, int] = field(default_factory=dict)
    reference_db: np.ndarray | None = None
    query_known: np.ndarray | None = None

    def __post_init__(self) -> None:
        query = np.asarray(self.query_pos)
        db = np.asarray(self.db_pos)
        if query.ndim != 1 or db.shape != query.shape:
            raise ValueError("query_pos and db_pos must be one-dimensional and of equal length")
        if query.size and not (np.issubdtype(query.dtype, np.integer) and np.issubdtype(db.dtype, np.integer)):
            raise ValueError("query_pos and db_pos must be integer positions")
        query, db = query.astype(np.int64), db.astype(np.int64)
        if query.size and (query.min() < 0 or query.max() >= self.n_query):
            raise ValueError(f"query_pos must lie in [0, {self.n_query})")
        if db.size and (db.min() < 0 or db.max() >= self.n_db):
            raise ValueError(f"db_pos must lie in [0, {self.n_db})")
        keys = np.unique(query * max(self.n_db, 1) + db)
        reference = self._per_query(self.reference_db, "reference_db", fill=-1)
        known = self._per_query(self.query_known, "query_known", fill=True)
        if reference.dtype != np.int64 and reference.size and not np.issubdtype(reference.dtype, np.integer):
            raise ValueError("reference_db must hold integer positions")
        reference = reference.astype(np.int64)
        if reference.size and (reference.min() < -1 or reference.max() >= self.n_db):
            raise ValueError(f"reference_db must lie in [-1, {self.n_db})")
        if known.dtype != bool:
            raise ValueError("query_known must be a boolean array")
        if np.any(~known[query]):
            raise ValueError("a query whose truth is unknown cannot have true matches")
        if np.any(reference[~known] >= 0):
            raise ValueError("a query whose truth is unknown cannot have a reference match")
        object.__setattr__(self, "n_db", int(self.n_db))
        object.__setattr__(self, "n_query", int(self.n_query))
        object.__setattr__(self, "query_pos", keys // max(self.n_db, 1))
        object.__setattr__(self, "db_pos", keys % max(self.n_db, 1))
        object.__setattr__(self, "tolerance", dict(self.tolerance))
        object.__setattr__(self, "reference_db", reference)
        object.__setattr__(self, "query_known", known.copy())
        with_reference = reference >= 0
        if np.any(with_reference):
            listed = self.is_correct(np.flatnonzero(with_reference), reference[with_reference])
            if not listed.all():
                first = int(np.flatnonzero(with_reference)[~listed][0])
                raise ValueError(f"reference match of query {first} is not one of its true matches")
        object.__setattr__(self, "counts", {**dict(self.counts), "pairs": int(keys.size)})

    def _per_query(self, values, name: str, *, fill) -> np.ndarray:
        if values is None:
            return np.full(int(self.n_query), fill)
        array = np.asarray(values)
        if array.shape != (int(self.n_query),):
            raise ValueError(f"{name} must have shape ({self.n_query},), got {array.shape}")
        return array

    def __len__(self) -> int:
        return int(self.query_pos.size)

    def _keys(self) -> np.ndarray:
        return self.query_pos * max(self.n_db, 1) + self.db_pos

    def has_true_match(self) -> np.ndarray:
        """bool (n_query,): True for queries with at least one correct database frame."""
        result = np.zeros(self.n_query, dtype=bool)
        result[self.query_pos] = True
        return result

    def known(self) -> np.ndarray:
        """bool (n_query,): True for queries whose truth is known (the only ones any metric counts)."""
        return self.query_known.copy()

    def is_correct(self, query_pos: np.ndarray, db_pos: np.ndarray) -> np.ndarray:
        """bool array of the broadcast shape: is ``db_pos`` a correct match for ``query_pos``?

        ``db_pos == -1`` means "no match proposed" and is never correct.
        """
        query, db = np.broadcast_arrays(np.asarray(query_pos), np.asarray(db_pos))
        if query.size and (query.min() < 0 or query.max() >= self.n_query):
            raise ValueError(f"query positions must lie in [0, {self.n_query})")
        if db.size and (db.min() < -1 or db.max() >= self.n_db):
            raise ValueError(f"database positions must lie in [-1, {self.n_db})")
        keys = self._keys()
        wanted = query.astype(np.int64) * max(self.n_db, 1) + db.astype(np.int64)
        found = np.searchsorted(keys, wanted)
        hit = np.zeros(wanted.shape, dtype=bool)
        inside = found < keys.size
        hit[inside] = keys[found[inside]] == wanted[inside]
        return hit & (db >= 0)

    def true_matches(self, q: int) -> np.ndarray:
        """int64 (K,): sorted database positions that are correct for query ``q``."""
        if not 0 <= q < self.n_query:
            raise ValueError(f"query position {q} outside [0, {self.n_query})")
        lo, hi = np.searchsorted(self.query_pos, [q, q + 1])
        return self.db_pos[lo:hi].copy()

    def metadata(self) -> dict[str, Any]:
        """What :func:`write_ground_truth` stores beside the pairs."""
        return {
            "kind": self.kind,
            "tolerance": self.tolerance,
            "n_db": self.n_db,
            "n_query": self.n_query,
            "counts": self.counts,
            "reference_db": [int(v) for v in self.reference_db],
            "unknown_queries": [int(v) for v in np.flatnonzero(~self.query_known)],
        }


def _points(xy: np.ndarray, name: str) -> np.ndarray:
    points = np.asarray(xy, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {points.shape}")
    return points


def by_position(db_xy: np.ndarray, query_xy: np.ndarray, *, radius_m: float) -> GroundTruth:
    """Ground truth by distance: database frames within ``radius_m`` of each query frame.

    Parameters
    ----------
    db_xy : float (n_db, 2), metres (x east, y north) of each database frame; NaN = no position.
    query_xy : float (n_query, 2), the same for the query frames, in the same projection.
    radius_m : the tolerance; a pair at exactly ``radius_m`` counts as a match (distance is
        ``np.hypot(dx, dy)``; candidates come from ``scipy.spatial.cKDTree``).
    """
    if not (np.isfinite(radius_m) and radius_m >= 0):
        raise ValueError(f"radius_m must be a non-negative finite number, got {radius_m!r}")
    db, query = _points(db_xy, "db_xy"), _points(query_xy, "query_xy")
    db_valid = np.isfinite(db).all(axis=1)
    query_valid = np.isfinite(query).all(axis=1)
    db_rows = np.flatnonzero(db_valid)
    query_rows = np.flatnonzero(query_valid)
    pairs_q: list[np.ndarray] = []
    pairs_d: list[np.ndarray] = []
    if db_rows.size and query_rows.size:
        from scipy.spatial import cKDTree  # only here: the import is slow

        tree = cKDTree(db[db_rows])
        # the tree finds candidates with a little slack; the stated rule (np.hypot <= radius_m)
        # then decides, so that a pair exactly on the boundary is always in
        slack = 1e-6 * max(1.0, float(radius_m))
        neighbours = tree.query_ball_point(query[query_rows], r=float(radius_m) + slack)
        for q, found in zip(query_rows, neighbours, strict=True):
            candidates = db_rows[np.asarray(found, dtype=np.int64)]
            offsets = db[candidates] - query[q]
            inside = candidates[np.hypot(offsets[:, 0], offsets[:, 1]) <= radius_m]
            pairs_q.append(np.full(len(inside), q, dtype=np.int64))
            pairs_d.append(inside)
    query_pos = np.concatenate(pairs_q) if pairs_q else np.zeros(0, np.int64)
    db_pos = np.concatenate(pairs_d) if pairs_d else np.zeros(0, np.int64)
    reference = np.full(len(query), -1, np.int64)
    positive = np.unique(query_pos)
    if positive.size:
        reference[positive] = _nearest_rows(db, db_rows, query[positive])
    gt = GroundTruth(
        n_db=len(db),
        n_query=len(query),
        query_pos=query_pos,
        db_pos=db_pos,
        reference_db=reference,
        query_known=query_valid,
        kind="position",
        tolerance={
            "radius_m": float(radius_m),
            "rule": "hypot(dx, dy) <= radius_m in the local metric projection (metres)",
        },
        counts={
            "db_without_position": int((~db_valid).sum()),
            "query_without_position": int((~query_valid).sum()),
        },
    )
    return _with_match_count(gt)


def _nearest_rows(db: np.ndarray, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
    """For each point, the row of ``db`` (among ``rows``) nearest by ``np.hypot``; ties: lower row."""
    offsets = db[rows][None, :, :] - points[:, None, :]
    distance = np.hypot(offsets[..., 0], offsets[..., 1])
    return rows[np.argmin(distance, axis=1)].astype(np.int64)


def by_frame_sync(
    db_frame_index: np.ndarray, query_frame_index: np.ndarray, *, tolerance_frames: int
) -> GroundTruth:
    """Ground truth by synchronised frame numbers: ``|db index - query index| <= tolerance_frames``.

    Parameters
    ----------
    db_frame_index : int (n_db,), the frame index (e.g. Nordland's 1 fps number) of each database frame.
    query_frame_index : int (n_query,), the same for the query frames.
    tolerance_frames : k >= 0.
    """
    if not (isinstance(tolerance_frames, (int, np.integer)) and tolerance_frames >= 0):
        raise ValueError(f"tolerance_frames must be a non-negative integer, got {tolerance_frames!r}")
    db = np.asarray(db_frame_index)
    query = np.asarray(query_frame_index)
    for name, values in (("db_frame_index", db), ("query_frame_index", query)):
        if values.ndim != 1 or (values.size and not np.issubdtype(values.dtype, np.integer)):
            raise ValueError(f"{name} must be a one-dimensional integer array")
    db, query = db.astype(np.int64), query.astype(np.int64)
    order = np.argsort(db, kind="stable")
    sorted_db = db[order]
    lo = np.searchsorted(sorted_db, query - tolerance_frames, side="left")
    hi = np.searchsorted(sorted_db, query + tolerance_frames, side="right")
    sizes = hi - lo
    query_pos = np.repeat(np.arange(len(query), dtype=np.int64), sizes)
    starts = np.repeat(lo - np.cumsum(sizes) + sizes, sizes)
    db_pos = order[starts + np.arange(sizes.sum())] if sizes.sum() else np.zeros(0, np.int64)
    gt = GroundTruth(
        n_db=len(db),
        n_query=len(query),
        query_pos=query_pos,
        db_pos=db_pos,
        reference_db=_counterparts(db, query, query_pos, db_pos),
        kind="frame_sync",
        tolerance={
            "frames": int(tolerance_frames),
            "rule": "|database frame_index - query frame_index| <= frames",
        },
    )
    return _with_match_count(gt)


def _counterparts(db: np.ndarray, query: np.ndarray, query_pos: np.ndarray, db_pos: np.ndarray) -> np.ndarray:
    """Per query, the true match whose frame index is nearest the query's (the same index when the
    database has it; ties: the lower database position), -1 for a query without a true match."""
    reference = np.full(len(query), -1, np.int64)
    if query_pos.size:
        gap = np.abs(db[db_pos] - query[query_pos])
        order = np.lexsort((db_pos, gap, query_pos))
        first = np.r_[True, query_pos[order][1:] != query_pos[order][:-1]]
        reference[query_pos[order][first]] = db_pos[order][first]
    return reference


def from_pairs(
    query_pos: np.ndarray,
    db_pos: np.ndarray,
    *,
    n_db: int,
    n_query: int,
    kind: str = "pairs",
    tolerance: dict[str, Any] | None = None,
    counts: dict[str, int] | None = None,
    reference_db: np.ndarray | None = None,
    query_known: np.ndarray | None = None,
) -> GroundTruth:
    """Ground truth from explicit pairs (0-based positions); duplicates are merged.

    ``reference_db`` (int (n_query,), -1 = none) names *the* correct match of each query where the
    source has one; without it no query has one (top-N-within-D is then undefined).
    """
    gt = GroundTruth(
        n_db=n_db,
        n_query=n_query,
        query_pos=np.asarray(query_pos, dtype=np.int64),
        db_pos=np.asarray(db_pos, dtype=np.int64),
        kind=kind,
        tolerance=tolerance if tolerance is not None else {"rule": "explicit pairs"},
        counts=counts or {},
        reference_db=reference_db,
        query_known=query_known,
    )
    return _with_match_count(gt)


def _with_match_count(gt: GroundTruth) -> GroundTruth:
    return GroundTruth(
        n_db=gt.n_db,
        n_query=gt.n_query,
        query_pos=gt.query_pos,
        db_pos=gt.db_pos,
        kind=gt.kind,
        tolerance=gt.tolerance,
        counts={**gt.counts, "queries_with_match": int(gt.has_true_match().sum())},
        reference_db=gt.reference_db,
        query_known=gt.query_known,
    )


def write_ground_truth(gt: GroundTruth, path: str | Path) -> None:
    """Write ``gt`` to ``path`` (Parquet, see module doc) atomically; same input, same bytes."""
    table = pa.table(
        {"query_pos": pa.array(gt.query_pos, pa.int64()), "db_pos": pa.array(gt.db_pos, pa.int64())}
    )
    meta = json.dumps(gt.metadata(), sort_keys=True)
    table = table.replace_schema_metadata({METADATA_KEY: meta.encode()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def read_ground_truth(path: str | Path) -> GroundTruth:
    """Read a file written by :func:`write_ground_truth`; InputError naming the file if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such ground-truth file")
    try:
        table = read_parquet_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise InputError(path, f"not a readable ground-truth file ({exc})") from exc
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise InputError(path, "Parquet file has no placebench ground-truth metadata")
    if table.column_names != ["query_pos", "db_pos"]:
        raise InputError(path, f"ground-truth columns are {table.column_names}, expected ['query_pos', 'db_pos']")
    meta = json.loads(raw)
    missing = {"kind", "tolerance", "n_db", "n_query", "counts", "reference_db", "unknown_queries"} - set(meta)
    if missing:
        raise InputError(path, f"ground-truth metadata lacks {sorted(missing)}")
    try:
        known = np.ones(int(meta["n_query"]), dtype=bool)
        known[np.asarray(meta["unknown_queries"], dtype=np.int64)] = False
        return GroundTruth(
            n_db=meta["n_db"],
            n_query=meta["n_query"],
            query_pos=numeric_column(table, "query_pos").astype(np.int64),
            db_pos=numeric_column(table, "db_pos").astype(np.int64),
            kind=meta["kind"],
            tolerance=meta["tolerance"],
            counts=meta["counts"],
            reference_db=np.asarray(meta["reference_db"], dtype=np.int64),
            query_known=known,
        )
    except (ValueError, IndexError, TypeError) as exc:
        raise InputError(path, f"inconsistent ground truth: {exc}") from exc
