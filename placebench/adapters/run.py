"""The adapter job: one adapter on one case, once per view, and its matches files.

Only what the job needs is imported (numpy, pyarrow, the adapters): the workflow runs one adapter
job per adapter and case, so their start-up time adds up.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from placebench.adapters import Matches
from placebench.adapters.registry import display_label, make_adapter
from placebench.atomic import atomic_path
from placebench.data.frametable import arrow_numbers, read_frame_table
from placebench.errors import InputError
from placebench.protocols.views import View, apply_view, view

#: Schema metadata key of every table the workflow writes: its JSON metadata.
TABLE_META = b"placebench"


def write_arrow_table(table: pa.Table, path: str | Path, *, metadata: dict | None = None) -> None:
    """Write ``table`` as Parquet (zstd), atomically, with JSON ``metadata`` under :data:`TABLE_META`."""
    schema_meta = {k: v for k, v in (table.schema.metadata or {}).items() if k != b"pandas"}
    if metadata is not None:
        schema_meta[TABLE_META] = json.dumps(metadata, sort_keys=True).encode()
    table = table.replace_schema_metadata(schema_meta)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def run_adapter(adapter_spec: str, *, db: str | Path, query: str | Path, views: dict[str, str | Path],
                plan: str | Path | None = None, tiles: list[str | Path] | None = None,
                features: tuple[str | Path, str | Path] | None = None, case: str | None = None,
                windows: Mapping[str, View] | None = None) -> None:
    """Run one adapter on a case, once per view; ``views`` maps view name -> output path and
    ``windows`` view name -> its :class:`~placebench.protocols.views.View` (the benchmark's
    :meth:`~placebench.protocols.benchmark.Benchmark.views_of`; without it, the default views).

    With ``plan`` (the case's tile plan, for an adapter that :mod:`placebench.adapters.tiles` can tile) the
    matches come from the tiles: ``tiles`` lists every tile file in the plan's order; without
    them (a case of one tile) the tiles are computed here, from ``features``, the features folders
    of the case's database and query traversals (:mod:`placebench.adapters.features`), or, without them,
    from the images. Without ``plan`` the adapter's
    ``match()`` runs on the whole case. The adapter sees read-only images and every output is
    checked; a failure raises :class:`~placebench.adapters.validation.AdapterError` naming the adapter,
    ``case`` (e.g. ``embedded/seasons/summer-winter``) and the view, and writes nothing.
    """
    from placebench.adapters.tiles import (
        case_features, match_case, match_case_features, read_case_plan, read_tile_plan, view_cannot_match,
    )
    from placebench.adapters.validation import check_matches, guard, read_only

    with guard(adapter_spec, case=case):
        adapter = make_adapter(adapter_spec)
    names = list(views)
    db_table, query_table = read_frame_table(db), read_frame_table(query)
    specs = [windows[name] if windows is not None else view(name, width=db_table.width) for name in names]
    impossible = {spec.name: reason for spec in specs
                  if (reason := view_cannot_match(adapter, spec, width=db_table.width, height=db_table.height))}
    if plan is not None and tiles:
        tile_plan = read_tile_plan(plan)
        if len(tiles) != len(tile_plan.tiles):
            raise InputError(plan, f"plans {len(tile_plan.tiles)} tiles, {len(tiles)} tile files given")
        found = match_case(adapter, None, None, plan=tile_plan, views=specs,
                           tiles=dict(zip(tile_plan.tiles, tiles)), skip=list(impossible), label=adapter_spec,
                           case=case)
    elif plan is not None and features is not None:
        tile_plan = read_case_plan(plan, db=db, n_db=len(db_table), query=query, n_query=len(query_table))
        found = match_case_features(adapter, case_features(features=tuple(features), frames=(db, query),
                                                           width=db_table.width, views=specs),
                                    plan=tile_plan, views=specs, skip=list(impossible), label=adapter_spec, case=case)
    elif plan is not None:
        tile_plan = read_case_plan(plan, db=db, n_db=len(db_table), query=query, n_query=len(query_table))
        found = match_case(adapter, db_table.images, query_table.images, plan=tile_plan, views=specs,
                           skip=list(impossible), label=adapter_spec, case=case)
    else:
        db_images, query_images = read_only(db_table.images), read_only(query_table.images)
        found = {}
        for spec in specs:
            if spec.name in impossible:
                continue
            with guard(adapter_spec, case=case, view=spec.name):
                found[spec.name] = adapter.match(*apply_view(db_images, query_images, spec))
    for name in found:
        with guard(adapter_spec, case=case, view=name):
            check_matches(found[name], n_db=len(db_table), n_query=len(query_table))
    for view_name, out in views.items():
        meta = {"adapter": adapter_spec, "label": display_label(adapter_spec), "parameters": adapter.parameters(),
                "view": view_name}
        if view_name in impossible:
            # not run: an empty matches file that says why; evaluation leaves the view out
            empty = Matches(np.zeros(0, np.int64), np.zeros(0, np.float64))
            write_matches(empty, out, metadata={**meta, NOT_RUN: impossible[view_name]})
        else:
            write_matches(found[view_name], out, metadata=meta)


#: Metadata key of a matches file for a view the adapter cannot match: the reason.
NOT_RUN = "not_run"


#: The matches file's column holding a single-image adapter's ranking (list of int64 per query).
RANKING_COLUMN = "ranking"


def write_matches(matches: Matches, out: str | Path, *, metadata: dict) -> None:
    """One row per query: ``query_index, matched_db_index, score`` (an unmatched query's NaN score
    stored as null), and for an adapter that ranks the database a fourth column ``ranking`` (its
    best database positions, best first)."""
    columns = {
        "query_index": arrow_numbers(np.arange(len(matches), dtype=np.int64)),
        "matched_db_index": arrow_numbers(matches.matched_db_index.astype(np.int64)),
        "score": arrow_numbers(matches.score.astype(np.float64), nan_is_null=True),
    }
    if matches.ranking is not None:
        ranking = np.asarray(matches.ranking, dtype=np.int64)
        offsets = np.arange(len(ranking) + 1, dtype=np.int32) * np.int32(ranking.shape[1])
        columns[RANKING_COLUMN] = pa.ListArray.from_arrays(arrow_numbers(offsets), arrow_numbers(ranking.ravel()))
    write_arrow_table(pa.table(columns), out, metadata=metadata)
