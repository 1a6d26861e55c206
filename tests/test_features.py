"""The describe stage in files: features written once per traversal, frame rate, window and
describer, with their provenance, each case side taking its frames' rows; through real Snakemake,
a descriptor adapter describes each (traversal, view window) exactly once, shared by every case
the traversal serves and by ``X`` and ``seq(X)``."""

from __future__ import annotations

import json
import re
import textwrap
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from tile_helpers import MINI_BENCHMARK, executed_outputs, make_mini_project
from workflow_helpers import snakemake
from plugin_helpers import install_plugin

from placebench.errors import InputError
from placebench.adapters.features import (
    case_feature_files, describe_frames, describer_name, read_features, read_side_features, view_windows,
    window_columns, window_name,
)
from placebench.adapters.registry import make_adapter
from placebench.adapters.testing import synthetic_route
from placebench.adapters.validation import AdapterError
from placebench.data.frametable import FrameTable, write_frame_table
from placebench.protocols.views import VIEWS

IMAGES = synthetic_route(9, seed=3)


def write_table(path: Path, images: np.ndarray, *, frame_index=None) -> Path:
    n = len(images)
    index = np.arange(n) if frame_index is None else np.asarray(frame_index)
    write_frame_table(FrameTable(images, index, np.arange(n, dtype=float), np.array(["x"] * n, dtype=object)), path)
    return path


def test_windows_name_the_columns_each_view_keeps():
    assert window_name(None) == "full" and window_columns("full") is None
    assert window_name((8, 56)) == "x8-56" and window_columns("x8-56") == (8, 56)
    # by the definition of the views: crop48-sS keeps 8..55 of the database, 8+S..55+S of the query;
    # offset40 of 64 columns keeps 0..37 of the database and 26..63 of the query
    assert view_windows("full", width=64) == ("full", "full")
    assert view_windows("crop48-s4", width=64) == ("x8-56", "x12-60")
    assert view_windows("offset40", width=64) == ("x0-38", "x26-64")
    for bad in ("x9", "x5-5", "left", "x-1-4"):
        with pytest.raises(ValueError, match="not a column window"):
            window_columns(bad)


def test_seq_reads_its_inner_adapters_features():
    assert describer_name("seq(hog)") == describer_name("seq-hog") == describer_name("hog") == "hog"
    assert describer_name("seqslam-ds20") == "seqslam-ds20"
    files = case_feature_files("d", "q", views=VIEWS, width=64)
    db_files = {pair[0] for pair in files.values()}
    query_files = {pair[1] for pair in files.values()}
    assert db_files == {"d/full.npy", "d/x8-56.npy", "d/x0-38.npy"}
    assert len(query_files) == 7 and "q/x14-62.npy" in query_files


def test_describe_writes_the_adapters_features_of_the_window_with_provenance(tmp_path):
    frames = write_table(tmp_path / "db.parquet", IMAGES, frame_index=np.arange(9) * 3)
    describe_frames("hog", frames, out=tmp_path / "f", windows=["x8-56"])
    hog = make_adapter("hog")
    expected = hog.describe(IMAGES[:, :, 8:56])
    found = read_features(tmp_path / "f" / "x8-56.npy", n_frames=len(IMAGES))
    assert found.not_run is None and found.rows.dtype == np.float32
    np.testing.assert_array_equal(found.rows, expected)
    np.testing.assert_array_equal(np.load(tmp_path / "f" / "x8-56.frames.npy"), np.arange(9) * 3)
    provenance = json.loads((tmp_path / "f" / "x8-56.json").read_text())
    assert provenance["describer"] == "hog" and provenance["window"] == "x8-56"
    assert provenance["parameters"] == {"cell_size": 8, "block_cells": 2, "bins": 9}
    assert provenance["shape"] == [9, expected.shape[1]] and provenance["frames"] == str(frames)
    assert re.fullmatch(r"[0-9a-f]{64}", provenance["frames_sha256"])


def test_each_window_describes_the_frames_of_the_sides_that_see_it_and_each_side_reads_its_rows(tmp_path):
    frames = write_table(tmp_path / "summer.parquet", IMAGES, frame_index=np.arange(10, 19))
    # two case sides of the traversal: positions 0, 2, 4, 6, 8 and positions 1, 2, 3
    first = write_table(tmp_path / "first.parquet", IMAGES[::2], frame_index=np.arange(10, 19, 2))
    second = write_table(tmp_path / "second.parquet", IMAGES[1:4], frame_index=[11, 12, 13])
    out = tmp_path / "sad"
    describe_frames("sad", frames, out=out, sides=[(first, ["full", "x0-38"]), (second, ["full", "x26-64"])])
    sad = make_adapter("sad").describe
    assert sorted(p.name for p in out.glob("*.json")) == ["full.json", "x0-38.json", "x26-64.json"]
    # full is seen by both sides: the union of their frames, in the traversal's order
    np.testing.assert_array_equal(np.load(out / "full.frames.npy"), [10, 11, 12, 13, 14, 16, 18])
    np.testing.assert_array_equal(np.load(out / "full.npy"), sad(IMAGES[[0, 1, 2, 3, 4, 6, 8]]))
    np.testing.assert_array_equal(np.load(out / "x0-38.frames.npy"), [10, 12, 14, 16, 18])
    np.testing.assert_array_equal(np.load(out / "x26-64.npy"), sad(IMAGES[1:4, :, 26:64]))
    assert json.loads((out / "x26-64.json").read_text())["sides"] == [str(second)]
    np.testing.assert_array_equal(read_side_features(out / "full.npy", side=second).rows, sad(IMAGES[1:4]))
    np.testing.assert_array_equal(read_side_features(out / "full.npy", side=first).rows, sad(IMAGES[::2]))
    np.testing.assert_array_equal(read_side_features(out / "x0-38.npy", side=first).rows, sad(IMAGES[::2, :, :38]))
    # frames 11 and 13 are not frames of the first side, the only one that sees x0-38
    with pytest.raises(InputError, match=re.escape(str(second)) + r": holds 2 frames that .*x0-38.npy lacks "
                                         r"\(first: frame index 11\)"):
        read_side_features(out / "x0-38.npy", side=second)
    stranger = write_table(tmp_path / "stranger.parquet", IMAGES[:2], frame_index=[10, 99])
    with pytest.raises(InputError, match=re.escape(str(stranger)) + ": holds 1 frames that .*summer.parquet lacks "
                                         r"\(first: frame index 99\)"):
        describe_frames("sad", frames, out=tmp_path / "other", sides=[(stranger, ["full"])])


def test_a_window_the_adapter_cannot_match_is_written_as_not_run(tmp_path, monkeypatch):
    from placebench.algorithms.hog import HOG

    monkeypatch.setattr(HOG, "min_size", (16, 16))
    frames = write_table(tmp_path / "db.parquet", IMAGES)
    describe_frames("hog", frames, out=tmp_path / "f", windows=["x0-10"])
    found = read_features(tmp_path / "f" / "x0-10.npy", n_frames=len(IMAGES))
    assert found.rows is None and found.not_run == "HOG needs images of at least 16x16 pixels, got 10x32"
    assert read_side_features(tmp_path / "f" / "x0-10.npy", side=frames).not_run == found.not_run


def test_describe_refuses_what_it_cannot_describe(tmp_path):
    frames = write_table(tmp_path / "db.parquet", IMAGES)
    with pytest.raises(AdapterError, match="declares no describe stage"):
        describe_frames("precomputed-matches", frames, out=tmp_path / "a", windows=["full"])
    with pytest.raises(InputError, match="exceeds the image width 64"):
        describe_frames("sad", frames, out=tmp_path / "b", windows=["x40-70"])
    twice = write_table(tmp_path / "twice.parquet", IMAGES[:2], frame_index=[4, 4])
    with pytest.raises(InputError, match=re.escape(str(twice)) + ": holds the same frame index twice"):
        describe_frames("sad", twice, out=tmp_path / "c", windows=["full"])
    assert not list(tmp_path.rglob("*.npy"))


def test_a_features_file_that_does_not_fit_the_case_is_an_input_error_naming_it(tmp_path):
    frames = write_table(tmp_path / "db.parquet", IMAGES)
    describe_frames("sad", frames, out=tmp_path / "sad", windows=["full"])
    with pytest.raises(InputError, match=re.escape(str(tmp_path / "sad" / "full.npy")) +
                       ": describes 9 frames, the case has 8"):
        read_features(tmp_path / "sad" / "full.npy", n_frames=8)
    (tmp_path / "sad" / "full.npy").write_bytes(b"garbage")
    with pytest.raises(InputError, match="not a features file"):
        read_features(tmp_path / "sad" / "full.npy", n_frames=9)


COUNTING = textwrap.dedent('''
    """A descriptor adapter that records every describe call in $COUNT_FILE."""
    import os
    from dataclasses import dataclass

    import numpy as np
    from scipy.spatial.distance import cdist

    from placebench.adapters import DescriptorAdapter


    @dataclass(frozen=True)
    class BlockParams:
        block: int = 4


    class BlockMeans(DescriptorAdapter):
        name, label, Params, variants = "blockmeans", "Block means", BlockParams, {"blockmeans": {}}

        def describe(self, images):
            with open(os.environ["COUNT_FILE"], "a") as log:
                log.write(f"{len(images)} {images.shape[2]}\\n")
            b = self.params.block
            n, h, w = images.shape
            cut = images[:, : h - h % b, : w - w % b].astype(np.float32)
            return cut.reshape(n, h // b, b, w // b, b).mean(axis=(2, 4)).reshape(n, -1)

        def compare(self, db_features, query_features, *, n_db):
            return cdist(db_features, query_features, metric="cityblock").astype(np.float32)
''')


def install_counting_adapter(site: Path, count_file: Path) -> dict[str, str]:
    env = install_plugin(site, "countingvpr", COUNTING, package=True,
                         entry_points={"placebench.adapters": {"blockmeans": "countingvpr:BlockMeans"}})
    return {**env, "COUNT_FILE": str(count_file)}


#: Three season pairs and an alternate split: summer is the database of two pairs (and both sides
#: of the split, at another rate), winter the query of one and the database of another, dusk the
#: query of two.
SHARED_BENCHMARK = {
    **MINI_BENCHMARK,
    "protocols": {
        "seasons": {"kind": "season_pairs", "ranked": True,
                    "pairs": [["summer", "winter"], ["summer", "dusk"], ["winter", "dusk"]]},
        "alternate": MINI_BENCHMARK["protocols"]["alternate"],
    },
    "adapters": ["blockmeans", "seq(blockmeans)"],
}


def test_a_run_describes_each_traversal_and_window_once_for_every_case_the_adapter_and_its_sequence_search(
        embedded_mini_dataset, tmp_path):
    # tiles of 16 frames: every case has several tiles, each reading the features of every view; the
    # metrics table needs every match (the report, figures and site add nothing to what is described)
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=16, benchmark=SHARED_BENCHMARK)
    count_file = tmp_path / "describe-calls.txt"
    result = snakemake(root, "results/tables/mini/metrics.parquet",
                       env=install_counting_adapter(tmp_path / "site", count_file))
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    tiles = executed_outputs(output, "tile")
    # each season case has 17..32 frames a side at 1 fps (30 s): 2 x 2 tiles, for both adapters; the split's
    # case is one tile, which its match job computes itself
    assert len(tiles) == 3 * 4 * 2, f"expected 2 x 2 tiles per season case and adapter, got {tiles}"
    described = executed_outputs(output, "describe")
    assert sorted(described) == sorted(f"results/features/mini/{t}/{rate}/blockmeans" for t, rate in (
        ("summer", "1fps"), ("winter", "1fps"), ("dusk", "1fps"), ("summer", "12fps"))), described
    calls = Counter(line.split()[1] for line in count_file.read_text().splitlines())
    # a database side sees three windows (full 64, crop 48, offset40's left 38 columns), a query
    # side seven (full, five crop shifts, offset40's right 38). At 1 fps summer is only a database
    # (3 windows), dusk only a query (7), winter both (7 + offset40's left = 8); at 12 fps summer is
    # both sides of the split (8). Per case side it would be 4 cases x (3 + 7) = 40 calls.
    assert calls == {"64": 4, "48": 1 + 5 + 5 + 5, "38": 1 + 2 + 1 + 2}, calls
    assert {p.name for p in (root / "results" / "features" / "mini").glob("*/*/*") if p.is_dir()} == {"blockmeans"}
    for pair in ("summer-winter", "summer-dusk", "winter-dusk"):
        matches = root / "results" / "matches" / "mini" / "seasons" / pair
        assert len(list((matches / "blockmeans").glob("*.parquet"))) == 7
        assert len(list((matches / "seq-blockmeans").glob("*.parquet"))) == 7


def test_the_describe_command_writes_every_window_of_a_side_from_one_read(tmp_path):
    import subprocess
    import sys

    frames = write_table(tmp_path / "summer.parquet", IMAGES)
    side = write_table(tmp_path / "query.parquet", IMAGES[2:], frame_index=np.arange(2, 9))
    out = tmp_path / "f" / "sad"
    command = [sys.executable, "-m", "placebench.cli", "describe", "sad", str(frames), "--out", str(out),
               "--side", str(side), "full,x26-64"]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    sad = make_adapter("sad")
    np.testing.assert_array_equal(np.load(out / "full.npy"), sad.describe(IMAGES[2:]))
    np.testing.assert_array_equal(np.load(out / "x26-64.npy"), sad.describe(np.ascontiguousarray(IMAGES[2:, :, 26:])))
    nothing = subprocess.run(command[:-3], capture_output=True, text=True)
    assert nothing.returncode == 2 and "give at least one --window or --side" in nothing.stderr


def test_a_frame_selection_keeps_the_rows_whose_number_has_a_chosen_residue(tmp_path):
    from placebench.adapters.features import FrameSelection, union_selection

    # frames 100..111, step 5, residues 0 and 2: frame numbers 100, 102, 105, 107, 110 (positions 0, 2, 5, 7, 10)
    by_frame = FrameSelection(5, (0, 2), "frame")
    assert by_frame.positions(np.arange(100, 112)).tolist() == [0, 2, 5, 7, 10]
    # by position the numbers are 0..11 whatever the frame indices: positions 0, 2, 5, 7, 10 too; from 101 by frame: 101 -> 1
    assert FrameSelection(5, (0, 2), "position").positions(np.arange(101, 113)).tolist() == [0, 2, 5, 7, 10]
    assert by_frame.positions(np.arange(101, 113)).tolist() == [1, 4, 6, 9, 11]
    assert FrameSelection.parse(by_frame.argument()) == by_frame and by_frame.argument() == "frame:5:0,2"
    for bad in ("frame:5:", "frame:5:5", "time:5:0", "frame:5:2,0"):
        with pytest.raises(ValueError, match="not a frame selection"):
            FrameSelection.parse(bad)
    assert union_selection([by_frame, FrameSelection(5, (3,), "frame")]) == FrameSelection(5, (0, 2, 3), "frame")
    assert union_selection([by_frame, None]) is None
    assert union_selection([by_frame, FrameSelection(6, (0,), "frame")]) is None

    frames = write_table(tmp_path / "t.parquet", IMAGES, frame_index=np.arange(20, 29))
    describe_frames("sad", frames, out=tmp_path / "f", windows=["full"], select=FrameSelection(4, (0, 1), "frame"))
    # frames 20..28 with residue 0 or 1 modulo 4: 20, 21, 24, 25, 28 (positions 0, 1, 4, 5, 8)
    index = np.load(tmp_path / "f" / "full.frames.npy")
    assert index.tolist() == [20, 21, 24, 25, 28]
    np.testing.assert_array_equal(np.load(tmp_path / "f" / "full.npy"), make_adapter("sad").describe(IMAGES[[0, 1, 4, 5, 8]]))
    assert json.loads((tmp_path / "f" / "full.json").read_text())["select"] == "frame:4:0,1"


def test_the_alternate_split_names_the_frames_it_uses():
    from placebench.adapters.features import FrameSelection
    from placebench.protocols.benchmark import load_benchmark

    bench = load_benchmark(Path(__file__).parents[1] / "benchmarks" / "embedded.yaml")
    seen = {case.pair: bench.protocol(case.protocol).frames_seen(bench, case) for case in bench.cases()}
    # a 90-frame step at the native rate: offset 1/6 is 15 frames, 5/6 is 75
    assert seen["summer-o1of6"] == FrameSelection(90, (0, 15), "frame")
    assert seen["summer-o5of6"] == FrameSelection(90, (0, 75), "frame")
    assert seen["summer-winter"] is None
