"""The describe stage in files: features written once per case side, window and describer, with
their provenance, and read by the tiles; through real Snakemake, a descriptor adapter describes
each (case side, view window) exactly once, shared by ``X`` and ``seq(X)``."""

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

from placebench.errors import InputError
from placebench.features import (
    case_feature_files, describe_frames, describer_name, read_features, view_windows, window_columns, window_name,
)
from placebench.frametable import FrameTable, write_frame_table
from placebench.registry import make_adapter
from placebench.testing import synthetic_route
from placebench.validation import AdapterError
from placebench.views import VIEWS

IMAGES = synthetic_route(9, seed=3)


def write_table(path: Path, images: np.ndarray) -> Path:
    n = len(images)
    write_frame_table(FrameTable(images, np.arange(n), np.arange(n, dtype=float), np.array(["x"] * n, dtype=object)),
                      path)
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
    files = case_feature_files("f", describer="hog", views=VIEWS, width=64)
    db_files = {pair[0] for pair in files.values()}
    query_files = {pair[1] for pair in files.values()}
    assert db_files == {"f/db/hog/full.npy", "f/db/hog/x8-56.npy", "f/db/hog/x0-38.npy"}
    assert len(query_files) == 7 and "f/query/hog/x14-62.npy" in query_files


def test_describe_writes_the_adapters_features_of_the_window_with_provenance(tmp_path):
    frames = write_table(tmp_path / "db.parquet", IMAGES)
    out = tmp_path / "f" / "x8-56.npy"
    describe_frames("hog", frames, outputs={"x8-56": out})
    hog = make_adapter("hog")
    expected = hog.describe(IMAGES[:, :, 8:56])
    found = read_features(out, n_frames=len(IMAGES))
    assert found.not_run is None and found.rows.dtype == np.float32
    np.testing.assert_array_equal(found.rows, expected)
    provenance = json.loads((tmp_path / "f" / "x8-56.json").read_text())
    assert provenance["describer"] == "hog" and provenance["window"] == "x8-56"
    assert provenance["parameters"] == {"cell_size": 8, "block_cells": 2, "bins": 9}
    assert provenance["shape"] == [9, expected.shape[1]] and provenance["frames"] == str(frames)
    assert re.fullmatch(r"[0-9a-f]{64}", provenance["frames_sha256"])


def test_a_window_the_adapter_cannot_match_is_written_as_not_run(tmp_path, monkeypatch):
    from algorithms.hog import HOG

    monkeypatch.setattr(HOG, "min_size", (16, 16))
    frames = write_table(tmp_path / "db.parquet", IMAGES)
    describe_frames("hog", frames, outputs={"x0-10": tmp_path / "narrow.npy"})
    found = read_features(tmp_path / "narrow.npy", n_frames=len(IMAGES))
    assert found.rows is None and found.not_run == "HOG needs images of at least 16x16 pixels, got 10x32"


def test_describe_refuses_what_it_cannot_describe(tmp_path):
    frames = write_table(tmp_path / "db.parquet", IMAGES)
    with pytest.raises(AdapterError, match="declares no describe stage"):
        describe_frames("precomputed-matches", frames, outputs={"full": tmp_path / "a.npy"})
    with pytest.raises(InputError, match="exceeds the image width 64"):
        describe_frames("sad", frames, outputs={"x40-70": tmp_path / "b.npy"})
    assert not list(tmp_path.glob("*.npy"))


def test_a_features_file_that_does_not_fit_the_case_is_an_input_error_naming_it(tmp_path):
    frames = write_table(tmp_path / "db.parquet", IMAGES)
    describe_frames("sad", frames, outputs={"full": tmp_path / "sad.npy"})
    with pytest.raises(InputError, match=re.escape(str(tmp_path / "sad.npy")) + ": describes 9 frames, the case has 8"):
        read_features(tmp_path / "sad.npy", n_frames=8)
    (tmp_path / "sad.npy").write_bytes(b"garbage")
    with pytest.raises(InputError, match="not a features file"):
        read_features(tmp_path / "sad.npy", n_frames=9)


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
    (site / "countingvpr").mkdir(parents=True)
    (site / "countingvpr" / "__init__.py").write_text(COUNTING)
    dist = site / "countingvpr-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: countingvpr\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[placebench.adapters]\nblockmeans = countingvpr:BlockMeans\n")
    return {"PYTHONPATH": str(site), "COUNT_FILE": str(count_file)}


def test_a_run_describes_each_case_side_and_window_once_for_the_adapter_and_its_sequence_search(
        embedded_mini_dataset, tmp_path):
    benchmark = {**MINI_BENCHMARK, "adapters": ["blockmeans", "seq(blockmeans)"]}
    # tiles of 10 frames: every case has several tiles, each reading the features of every view
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=10, benchmark=benchmark)
    count_file = tmp_path / "describe-calls.txt"
    result = snakemake(root, "all", env=install_counting_adapter(tmp_path / "site", count_file))
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    tiles = executed_outputs(result.stdout + result.stderr, "tile")
    assert len(tiles) >= 2 * 2 * 4, f"expected several tiles per case and adapter, got {tiles}"
    calls = Counter(line.split()[1] for line in count_file.read_text().splitlines())
    # two cases (summer-winter, the alternate split); per case the database is seen through three
    # windows (full 64, crop 48, offset40 38) and the query through seven (full, five crop shifts, offset40)
    assert calls == {"64": 2 * 2, "48": 2 * (1 + 5), "38": 2 * 2}, calls
    features = root / "results" / "features" / "mini"
    assert {p.name for p in features.glob("*/*/*/*") if p.is_dir()} == {"blockmeans"}
    matches = root / "results" / "matches" / "mini" / "seasons" / "summer-winter"
    assert len(list((matches / "blockmeans").glob("*.parquet"))) == len(list((matches / "seq-blockmeans").glob("*.parquet"))) == 7


def test_the_describe_command_writes_every_window_of_a_side_from_one_read(tmp_path):
    import subprocess
    import sys

    frames = write_table(tmp_path / "query.parquet", IMAGES)
    out = tmp_path / "f" / "query" / "sad"
    command = [sys.executable, "-m", "placebench.cli", "describe", "sad", str(frames), "--window", "full",
               "--out", str(out / "full.npy"), "--window", "x26-64", "--out", str(out / "x26-64.npy")]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    sad = make_adapter("sad")
    np.testing.assert_array_equal(np.load(out / "full.npy"), sad.describe(IMAGES))
    np.testing.assert_array_equal(np.load(out / "x26-64.npy"), sad.describe(np.ascontiguousarray(IMAGES[:, :, 26:])))
    unpaired = subprocess.run(command[:-2], capture_output=True, text=True)
    assert unpaired.returncode == 2 and "one --out per --window" in unpaired.stderr
