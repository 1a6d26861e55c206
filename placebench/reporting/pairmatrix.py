"""The distance matrix of a pair as a picture: every database frame against every query frame.

The distances are those of the adapter's compare stage on the features its describe jobs wrote
of the full images of the case's traversals (:mod:`placebench.adapters.features`; the rows of the case's
frames), computed in blocks of database rows and
mean-pooled to at most ``size`` x ``size`` cells, so that a case of tens of thousands of frames
draws in bounded memory. The ground truth's reference match of each query (where it names one)
is drawn over it: a good adapter's valley follows that line. Colours span the 1st percentile
of the pooled distances to their median (cells above it share the last colour).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from placebench.atomic import atomic_path
from placebench.errors import InputError

#: Cells per axis of the picture, at most.
SIZE = 400
#: Database rows compared at a time.
BLOCK_ROWS = 2048


def pool_edges(n: int, *, size: int = SIZE) -> np.ndarray:
    """Edges of ``min(n, size)`` nearly equal runs of 0..n-1; int64 (cells + 1,)."""
    cells = max(1, min(n, size))
    return np.linspace(0, n, cells + 1).round().astype(np.int64)


def pooled_distances(adapter, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int,
                     size: int = SIZE, block_rows: int = BLOCK_ROWS) -> np.ndarray:
    """The adapter's distances between every database and query feature row, mean-pooled.

    Parameters
    ----------
    adapter : a :class:`placebench.adapters.DescriptorAdapter`.
    db_features, query_features : its features of the database and query frames (N, ...), (M, ...).
    n_db : database frames of the whole case (what the compare stage divides by, if anything).

    Returns
    -------
    ndarray of float64, shape (min(N, size), min(M, size)): cell (i, j) is the mean distance over
    its run of database rows and its run of query columns (:func:`pool_edges`).
    """
    rows, columns = pool_edges(len(db_features), size=size), pool_edges(len(query_features), size=size)
    pooled = np.zeros((len(rows) - 1, len(columns) - 1))
    width = np.diff(columns)
    for start in range(0, len(db_features), block_rows):
        stop = min(start + block_rows, len(db_features))
        block = np.asarray(adapter.compare(db_features[start:stop], query_features, n_db=n_db), dtype=np.float64)
        column_sums = np.add.reduceat(block, columns[:-1], axis=1)
        owner = np.searchsorted(rows, np.arange(start, stop), side="right") - 1
        np.add.at(pooled, owner, column_sums)
    return pooled / np.diff(rows)[:, None] / width[None, :]


def _load_features(folder: str | Path, *, side: str | Path) -> np.ndarray:
    from placebench.adapters.features import FULL_WINDOW, feature_file, read_side_features

    path = feature_file(folder, window=FULL_WINDOW)
    found = read_side_features(path, side=side)
    if found.rows is None or len(found.rows) == 0:
        raise InputError(path, "holds no features: the adapter did not describe the full images")
    return np.asarray(found.rows)


def pair_matrix_figure(spec: str, db_features: str | Path, query_features: str | Path, gt: str | Path, *,
                       frames: tuple[str | Path, str | Path], out: str | Path, title: str) -> None:
    """Draw the pooled distance matrix of variant ``spec`` on one case, from the features folders of
    its database and query traversals (the rows of the case sides whose frame tables are
    ``frames``) and the case's ground truth, to the PNG ``out`` (atomically)."""
    from placebench.adapters.registry import make_adapter
    from placebench.reporting.figures import plt
    from placebench.truth.groundtruth import read_ground_truth

    adapter = make_adapter(spec)
    db, query = _load_features(db_features, side=frames[0]), _load_features(query_features, side=frames[1])
    truth = read_ground_truth(gt)
    if (truth.n_db, truth.n_query) != (len(db), len(query)):
        raise InputError(gt, f"is ground truth of {truth.n_db} x {truth.n_query} frames, the features are "
                             f"{len(db)} x {len(query)}")
    pooled = pooled_distances(adapter, db, query, n_db=len(db))
    rows, columns = pool_edges(len(db)), pool_edges(len(query))
    fig, ax = plt.subplots(figsize=(5, 4.4))
    # colours span the 1st percentile to the median: the few similar cells are what a reader looks for,
    # and a few black or blank frames would otherwise squash them into one colour
    low, high = np.percentile(pooled, [1, 50])
    image = ax.imshow(pooled, cmap="viridis", interpolation="nearest", aspect="auto", vmin=low,
                      vmax=high if high > low else low + 1, extent=(-0.5, len(query) - 0.5, len(db) - 0.5, -0.5))
    reference = np.asarray(truth.reference_db if truth.reference_db is not None else [], dtype=np.int64)
    known = np.flatnonzero(reference >= 0) if len(reference) else np.zeros(0, np.int64)
    if known.size:
        ax.plot(known, reference[known], ",", color="white", alpha=0.35)
    ax.set(xlabel="query frame", ylabel="database frame", title=title)
    ax.set_xlim(-0.5, len(query) - 0.5)
    ax.set_ylim(len(db) - 0.5, -0.5)
    fig.colorbar(image, ax=ax, label="distance (lower = more similar)")
    if len(rows) - 1 < len(db) or len(columns) - 1 < len(query):
        ax.text(0.0, -0.16, f"mean-pooled to {len(rows) - 1} x {len(columns) - 1} cells", transform=ax.transAxes,
                fontsize=7)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png", metadata={"Software": None})
    plt.close(fig)


def pair_matrix_figures(gt: str | Path, *, frames: tuple[str | Path, str | Path],
                        matrices: Sequence[tuple[str, str | Path, str | Path, str | Path, str]]) -> None:
    """:func:`pair_matrix_figure` of several variants on one case (the pair-matrix job): each of
    ``matrices`` is (spec, database features folder, query features folder, PNG, title)."""
    for spec, db_features, query_features, out, title in matrices:
        pair_matrix_figure(spec, db_features, query_features, gt, frames=frames, out=out, title=title)


def matrix_describers(bench) -> dict[str, str]:
    """Describer name -> variant of every algorithm with a describe stage among ``bench``'s
    adapters that can match its full frames, seen as the input it declares (the first variant
    listed; ``seq(x)`` counts as ``x``), in the definition's order."""
    from placebench.adapters.features import describer_name, describer_spec
    from placebench.adapters.registry import make_adapter
    from placebench.adapters.tiles import is_tiled

    chosen = {}
    width, height = bench.frames["width"], bench.frames["height"]
    for spec in bench.adapters:
        inner = describer_spec(spec)
        adapter = make_adapter(inner)
        if is_tiled(adapter) and adapter.name not in chosen and adapter.cannot_match(
                *adapter.input.size((width, height))) is None:
            chosen[adapter.name] = inner
    return {describer_name(spec): spec for spec in chosen.values()}


def pair_matrices(bench, *, reports: str | Path) -> list[dict]:
    """The distance-matrix pictures of ``bench``: one per case of its ranked protocol and per
    algorithm of :func:`matrix_describers`, each ``{"protocol", "pair", "describer", "spec", "label", "path"}``."""
    from placebench.adapters.registry import display_label

    chosen = matrix_describers(bench)
    protocol = bench.ranked_protocol()
    return [{"protocol": protocol, "pair": case.pair, "describer": name, "spec": spec,
             "label": display_label(spec),
             "path": f"{reports}/{bench.name}/matrices/{protocol}/{case.pair}/{name}.png"}
            for case in bench.cases() if case.protocol == protocol for name, spec in chosen.items()]
