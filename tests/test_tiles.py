"""Tiles: the quadratic work cut into blocks, matched tile-wise, identical whatever the tile size."""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from tile_helpers import differing_tables, executed_outputs, make_mini_project, set_tile_size, table_files
from workflow_helpers import REPO, run_snakemake

from placebench.adapters import DescriptorAdapter, DistanceAdapter, Matcher, Matches
from placebench.adapters import tiles
from placebench.adapters.distances import squared_euclidean
from placebench.adapters.features import Features
from placebench.adapters.registry import make_adapter
from placebench.adapters.testing import synthetic_route
from placebench.errors import AdapterError, InputError
from placebench.adapters.tiles import (
    FAIL_ENV, TileGrid, blocks, compute_tile, describe_case, is_tiled, match_case, match_case_features, plan_tiles,
    read_case_plan, tile_files, write_tile, write_tile_plan,
)
from placebench.protocols.views import VIEWS, apply_view

DB = synthetic_route(23, seed=1)
QUERY = np.clip(synthetic_route(23, seed=1)[2:21].astype(np.int16) + 9, 0, 255).astype(np.uint8)


# -- the plan -------------------------------------------------------------------------------------


@pytest.mark.parametrize("n, size", [(0, 4), (1, 4), (12, 4), (13, 4), (5, 512)])
def test_blocks_cover_every_frame_once_in_order(n, size):
    found = blocks(n, size)
    covered = [i for a, b in found for i in range(a, b)]
    assert covered == list(range(n))
    assert all(b - a == size for a, b in found[:-1])
    assert all(0 < b - a <= size for a, b in found)


def test_blocks_refuse_a_size_below_one():
    with pytest.raises(ValueError, match="positive"):
        blocks(10, 0)


def test_plan_lists_every_tile_row_major():
    plan = plan_tiles(10, 7, size=4)
    assert plan.rows == [(0, 4), (4, 8), (8, 10)]
    assert plan.columns == [(0, 4), (4, 7)]
    assert plan.tiles == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1)]
    assert list(tile_files("t", plan).values())[:2] == ["t/r0-c0.npy", "t/r0-c1.npy"]


def test_tile_plan_file_holds_the_case_sizes_and_is_checked_against_the_case(tmp_path):
    from placebench.data.frametable import FrameTable, write_frame_table

    def table(n):
        return FrameTable(DB[:n], np.arange(n), np.arange(n, dtype=float), np.array(["x"] * n, dtype=object))

    write_frame_table(table(9), tmp_path / "db.parquet")
    write_frame_table(table(5), tmp_path / "query.parquet")
    write_tile_plan(tmp_path / "db.parquet", tmp_path / "query.parquet", size=4, out=tmp_path / "plan.json")
    assert json.loads((tmp_path / "plan.json").read_text()) == {"n_db": 9, "n_query": 5, "size": 4}
    plan = read_case_plan(tmp_path / "plan.json", db="db", n_db=9, query="query", n_query=5)
    assert len(plan.tiles) == 3 * 2
    with pytest.raises(InputError, match="query: has 6 frames, the tile plan .* was made for 5"):
        read_case_plan(tmp_path / "plan.json", db="db", n_db=9, query="query", n_query=6)


def test_unreadable_plan_or_case_table_is_an_input_error_naming_the_file(tmp_path):
    from placebench.adapters.tiles import frame_count, read_tile_plan

    (tmp_path / "plan.json").write_text('{"n_db": 3}')
    with pytest.raises(InputError, match=re.escape(str(tmp_path / "plan.json")) + ": not a tile plan"):
        read_tile_plan(tmp_path / "plan.json")
    (tmp_path / "db.parquet").write_bytes(b"not parquet")
    with pytest.raises(InputError, match=re.escape(str(tmp_path / "db.parquet")) + ": not a readable frame table"):
        frame_count(tmp_path / "db.parquet")


# -- which adapters are tiled -----------------------------------------------------------------------


@dataclass(frozen=True)
class NoParams:
    pass


class OnlyMatch(Matcher):
    """A third party's matcher: nothing but match()."""

    name, label, variants, Params = "only-match", "Only match", {"only-match": {}}, NoParams

    def match(self, db, query):
        return Matches(np.zeros(len(query), np.int64), np.zeros(len(query)))


def test_a_descriptor_adapter_cannot_define_its_own_match():
    with pytest.raises(TypeError, match="derive from Matcher to match otherwise"):
        class RatioDistance(DistanceAdapter):  # noqa: F841 - refused at its definition
            name, label, variants, Params = "ratio", "Ratio", {"ratio": {}}, NoParams

            def distance_matrix(self, db, query):
                return np.ones((len(db), len(query)), np.float32)

            def match(self, db, query):
                return Matches(np.zeros(len(query), np.int64), np.ones(len(query)))


def test_matchers_without_stages_are_not_tiled_and_the_others_are_by_their_declared_search():
    assert not is_tiled(OnlyMatch())
    searches = {spec: type(make_adapter(spec).search).__name__ for spec in ("sad", "hog", "seqslam", "seq(hog)")}
    assert all(is_tiled(make_adapter(spec)) for spec in searches)
    assert searches == {"sad": "NearestSearch", "hog": "NearestSearch", "seqslam": "SequenceSearch",
                        "seq(hog)": "SequenceSearch"}
    assert make_adapter("seqslam-ds20").search.params.ds == 20


def test_the_tiler_never_imports_or_names_a_builtin_adapter():
    library = Path(REPO) / "placebench"
    for path in library.rglob("*.py"):
        text = path.read_text()
        assert not re.search(r"^\s*(import algorithms|from algorithms)", text, re.M), path
    tiles = (library / "adapters/tiles.py").read_text()
    assert not re.search(r"isinstance\([^)]*(SeqSLAM|SequenceMatcher|SAD|HOG)\b", tiles)
    assert not re.search(r"type\(adapter\)\.match|\.preprocess\b|\.inner\b", tiles)


# -- tiles give exactly the whole computation ---------------------------------------------------------


@pytest.mark.filterwarnings("ignore:ds = 5 is odd")
@pytest.mark.parametrize(
    "spec", ["seqslam", "seqslam-no-contrast", "seqslam-no-patchnorm", "seqslam-ds5", "seqslam-velcorr", "sad",
             "hog", "seq(sad)", "seq(hog)"],
)
def test_matches_from_tiles_equal_the_whole_case_bit_for_bit(spec):
    adapter = make_adapter(spec)
    whole = {view: adapter.match(*apply_view(DB, QUERY, view)) for view in VIEWS}
    # 1 and 3: the contrast and search halos (5 rows, 5 columns) span several tiles; 512: one tile
    for size in (1, 3, 7, 512):
        tiled = match_case(adapter, DB, QUERY, plan=plan_tiles(len(DB), len(QUERY), size=size), views=VIEWS)
        for view in VIEWS:
            assert np.array_equal(tiled[view].matched_db_index, whole[view].matched_db_index), (size, view)
            assert tiled[view].score.tobytes() == whole[view].score.tobytes(), (size, view)
    assert (whole["full"].matched_db_index >= 0).sum() >= len(QUERY) // 2  # a real matching, not all unmatched


class Projection(DescriptorAdapter):
    """A descriptor adapter: each image projected on 128 fixed random directions, L2-normalised and
    quantised to integers of -32..32, compared by squared Euclidean distance. Its distances are
    exact in float32 however the blocks are cut (BLAS rounds a product of float descriptors
    differently in a product of another shape), so a test of the search sees the search alone."""

    name, label, variants, Params = "projection", "Projection", {"projection": {}}, NoParams

    def describe(self, images):
        flat = images.reshape(len(images), -1).astype(np.float32)
        descriptors = flat @ np.random.default_rng(5).standard_normal((flat.shape[1], 128)).astype(np.float32)
        return np.round(32 * descriptors / np.linalg.norm(descriptors, axis=1, keepdims=True))

    def compare(self, db_features, query_features, *, n_db):
        return squared_euclidean(db_features, query_features)


def _features_of(adapter, db, query):
    """The case's features as the match job reads them, and the views the adapter cannot match."""
    found = describe_case(adapter, db, query, views=VIEWS)
    features = {name: (Features(None, "too small", {}),) * 2 if pair is None
                else (Features(pair[0], None, {}), Features(pair[1], None, {})) for name, pair in found.items()}
    return features, [name for name, pair in found.items() if pair is None]


LONG_DB = synthetic_route(140, seed=4)
LONG_QUERY = np.clip(synthetic_route(140, seed=4)[::-1].astype(np.int16) - 7, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("spec", ["sad", "hog", "projection"])
@pytest.mark.parametrize("db, query", [(DB, QUERY), (QUERY, DB), (LONG_DB, LONG_QUERY)], ids=["23x19", "19x23", "140x140"])
def test_matches_from_features_strip_by_strip_equal_the_tiles_byte_for_byte(spec, db, query, monkeypatch):
    adapter = Projection() if spec == "projection" else make_adapter(spec)
    features, skip = _features_of(adapter, db, query)
    one_tile = plan_tiles(len(db), len(query), size=512)
    # the matches of a case of one tile, the whole distance matrix computed and searched at once
    expected = match_case(adapter, db, query, plan=one_tile, views=VIEWS, skip=skip)
    for columns in (1, 7, 64, 1024):  # strips of one query, of several, the whole case
        monkeypatch.setattr(tiles, "STRIP_BYTES", columns * 4 * len(db))
        found = match_case_features(adapter, features, plan=one_tile, views=VIEWS, skip=skip)
        assert list(found) == list(expected)
        for view in expected:
            for field in ("matched_db_index", "score", "ranking"):
                assert getattr(found[view], field).tobytes() == getattr(expected[view], field).tobytes(), (columns, view)
    assert (expected["full"].matched_db_index == found["full"].matched_db_index).all()
    if len(db) == len(query) == 140:  # the reversed route: query i is database frame 139 - i
        assert (expected["full"].matched_db_index == np.arange(139, -1, -1)).mean() >= 0.9


def test_matches_from_features_never_hold_the_whole_distance_matrix(monkeypatch):
    adapter = Projection()
    features, skip = _features_of(adapter, LONG_DB, LONG_QUERY)
    shapes = []
    compare = adapter.compare
    monkeypatch.setattr(adapter, "compare", lambda db, query, *, n_db: shapes.append((len(db), len(query))) or
                        compare(db, query, n_db=n_db))
    monkeypatch.setattr(tiles, "STRIP_BYTES", 64 * 4 * 140)  # 64 columns of 140 float32 distances
    match_case_features(adapter, {"full": features["full"]}, plan=plan_tiles(140, 140, size=512), views=["full"])
    # 140 queries in strips of at most 64: three strips of the whole database, of 47, 46 and 47
    # queries (at 140 * 1/3 and 140 * 2/3, rounded), each with its spot check of 4 x 4 pairs
    assert shapes == [(140, 47), (4, 4), (140, 46), (4, 4), (140, 47), (4, 4)]


def test_a_strip_that_breaks_the_contract_names_the_adapter_the_case_and_the_view(monkeypatch):
    class Broken(Projection):
        def compare(self, db_features, query_features, *, n_db):
            distances = squared_euclidean(db_features, query_features)
            distances[-1, -1] = np.nan
            return distances

    adapter = Broken()
    features, _ = _features_of(adapter, LONG_DB, LONG_QUERY)
    monkeypatch.setattr(tiles, "STRIP_BYTES", 64 * 4 * 140)
    with pytest.raises(AdapterError, match=r"adapter 'broken-label' \(case c1, view full\).*non-finite.*database 139, query 46"):
        match_case_features(adapter, features, plan=plan_tiles(140, 140, size=512), views=["full"],
                            label="broken-label", case="c1")


def test_tile_files_give_the_same_matches_as_tiles_in_memory(tmp_path):
    adapter = make_adapter("seqslam")
    plan = plan_tiles(len(DB), len(QUERY), size=6)
    paths = tile_files(tmp_path, plan)
    for (r, c), path in paths.items():
        write_tile(compute_tile(adapter, DB, QUERY, plan=plan, row=r, col=c, views=VIEWS), path)
    from_files = match_case(adapter, None, None, plan=plan, views=VIEWS, tiles=paths)
    in_memory = match_case(adapter, DB, QUERY, plan=plan, views=VIEWS)
    for view in VIEWS:
        assert from_files[view].score.tobytes() == in_memory[view].score.tobytes()
        assert np.array_equal(from_files[view].matched_db_index, in_memory[view].matched_db_index)


def test_a_tile_is_the_block_of_the_whole_distance_matrix_for_every_view():
    adapter = make_adapter("hog")
    plan = plan_tiles(len(DB), len(QUERY), size=8)
    tile = compute_tile(adapter, DB, QUERY, plan=plan, row=1, col=2, views=VIEWS)
    assert tile.shape == (len(VIEWS), 8, 3) and tile.dtype == np.float32
    for k, view in enumerate(VIEWS):
        db_view, query_view = apply_view(DB, QUERY, view)
        whole = adapter.compare(adapter.describe(db_view), adapter.describe(query_view), n_db=len(DB))
        assert np.array_equal(tile[k], whole[8:16, 16:19])


def test_grid_reads_any_rectangle_across_tile_borders():
    plan = plan_tiles(7, 5, size=3)
    whole = np.arange(2 * 7 * 5, dtype=np.float32).reshape(2, 7, 5)
    tiles = {(r, c): whole[:, a:b, cc:d] for r, (a, b) in enumerate(plan.rows) for c, (cc, d) in enumerate(plan.columns)}
    grid = TileGrid(plan, tiles)
    assert np.array_equal(grid.block(1, rows=(2, 7), columns=(1, 4)), whole[1, 2:7, 1:4])
    with pytest.raises(ValueError, match="r2-c1"):
        TileGrid(plan, {k: v for k, v in tiles.items() if k != (2, 1)})


def test_a_damaged_tile_file_is_an_input_error_naming_it(tmp_path):
    plan = plan_tiles(4, 4, size=2)
    paths = tile_files(tmp_path, plan)
    for (r, c), path in paths.items():
        write_tile(np.zeros((len(VIEWS), 2, 2), np.float32), path)
    write_tile(np.zeros((len(VIEWS), 2, 3), np.float32), paths[(1, 0)])
    with pytest.raises(InputError, match=re.escape(str(paths[(1, 0)]))):
        match_case(make_adapter("sad"), None, None, plan=plan, views=VIEWS, tiles=paths)


def test_injected_failure_leaves_no_tile(tmp_path, monkeypatch):
    path = tmp_path / "r0-c0.npy"
    monkeypatch.setenv(FAIL_ENV, str(path))
    with pytest.raises(RuntimeError, match="failure injected"):
        write_tile(np.zeros((1, 1, 1), np.float32), path)
    assert list(tmp_path.iterdir()) == []


# -- resources ------------------------------------------------------------------------------------------


def test_every_rule_declares_threads_memory_and_runtime():
    rules = {}
    for path in sorted((REPO / "workflow" / "rules").glob("*.smk")):
        # a rule defined in a loop (one per benchmark and protocol) is `rule:` with `name: f"<name>_..."`
        for block in re.split(r"^(?=[ ]*(?:rule|checkpoint) ?\w*:\n)", path.read_text(), flags=re.MULTILINE)[1:]:
            named = re.match(r"\s*(?:rule|checkpoint) (\w+):", block) or re.search(r'name:\s+f"([a-z_]+?)_\{', block)
            rules[named.group(1)] = block.split("\n\n\n")[0]
    assert {"adapter", "tile", "tile_plan", "frames", "case", "evaluate", "report"} <= set(rules)
    lacking = {name: [key for key in ("threads:", "mem_mb=", "runtime=") if key not in block]
               for name, block in rules.items()}
    assert {name: keys for name, keys in lacking.items() if keys} == {}


# -- the workflow: several tile sizes, a failing tile ----------------------------------------------------


def _tile_jobs(log: str) -> list[str]:
    return executed_outputs(log, "tile")


@pytest.fixture(scope="module")
def one_tile_run(tmp_path_factory, embedded_mini_dataset) -> Path:
    """The mini configuration with the default tile size: every case is one tile."""
    root = make_mini_project(tmp_path_factory.mktemp("tiles512"), embedded_mini_dataset, tile_size=512)
    result = run_snakemake(root, "-j2", "all")
    assert result.returncode == 0, result.stderr[-4000:]
    assert _tile_jobs(result.stderr) == []
    return root


def _copy_with_tile_size(source: Path, target: Path, size: int) -> Path:
    shutil.copytree(source, target, symlinks=True)
    set_tile_size(target, size)
    return target


def test_a_failing_tile_fails_the_run_and_the_rerun_computes_only_what_is_missing(one_tile_run, tmp_path):
    root = _copy_with_tile_size(one_tile_run, tmp_path / "tiles13", 13)
    failing = "results/tiles/mini/seasons/summer-winter/seqslam/r1-c2.npy"

    failed = run_snakemake(root, "-j2", "--keep-going", "all", env={FAIL_ENV: failing})

    assert failed.returncode != 0
    assert re.search(r"Error in rule tile:.*?output: " + re.escape(failing), failed.stderr, re.DOTALL)
    assert "failure injected" in (root / "logs/tiles/mini/seasons/summer-winter/seqslam/r1-c2.log").read_text()
    ran = _tile_jobs(failed.stderr)
    assert len(ran) == 2 * 9  # seqslam and sad on the 30 x 30 season pair: 3 x 3 tiles each
    # sad's tiles were matched and removed (temporary files); seqslam's wait for the missing one
    kept = {path: (root / path).stat().st_mtime_ns for path in ran if "/seqslam/" in path and path != failing}
    assert len(kept) == 8 and not (root / failing).exists()
    matched = " ".join(executed_outputs(failed.stderr, "adapter_mini_seasons"))  # the season pairs' match rule
    assert "seasons/summer-winter/sad/full.parquet" in matched
    assert "seasons/summer-winter/seqslam/" not in matched

    # --notemp keeps the tiles after their match job, to look at them
    rerun = run_snakemake(root, "-j2", "--notemp", "all")

    assert rerun.returncode == 0, rerun.stderr[-4000:]
    assert _tile_jobs(rerun.stderr) == [failing]
    assert {path: (root / path).stat().st_mtime_ns for path in kept} == kept
    assert (root / failing).exists()
    assert differing_tables(one_tile_run, root) == []


@pytest.mark.parametrize("size", [17])
def test_tables_are_byte_identical_whatever_the_tile_size(one_tile_run, tmp_path, size):
    root = _copy_with_tile_size(one_tile_run, tmp_path / f"tiles{size}", size)

    result = run_snakemake(root, "-j2", "all")

    assert result.returncode == 0, result.stderr[-4000:]
    assert len(_tile_jobs(result.stderr)) == 2 * 4  # 30 x 30 frames in 17-frame blocks, two adapters
    plan = json.loads((root / "results/tiles/mini/alternate/summer-o1of2/plan.json").read_text())
    assert plan["size"] == size
    assert differing_tables(one_tile_run, root) == []
    compared = {str(path) for path in table_files(root)}
    assert {"results/tables/mini/metrics.parquet", "results/tables/mini/curves.csv",
            "reports/mini/leaderboard.csv"} <= compared


def test_a_view_argument_reads_back_as_its_view_and_bad_windows_are_named():
    from placebench.adapters.tiles import parse_view_argument, view_argument
    from placebench.protocols.views import View

    # offset40 of 128 columns: round(0.4 * 128) = 51, database 0..76, query 51..127
    offset = View("offset40", (0, 77), (51, 128), 51, offset=True)
    assert view_argument(offset) == "offset40:x0-77:x51-128"
    back = parse_view_argument("offset40:x0-77:x51-128")
    assert (back.name, back.db_columns, back.query_columns) == ("offset40", (0, 77), (51, 128))
    assert parse_view_argument("full:full:full").db_columns is None
    assert parse_view_argument("crop48-s0") is None  # a default view, by name
    with pytest.raises(InputError, match="crop:x9:full: is not a view"):
        parse_view_argument("crop:x9:full")
