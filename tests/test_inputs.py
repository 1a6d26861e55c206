"""Inputs an adapter declares: frames of its own size and colour, extracted once per traversal,
rate and input, cut at the views' places; the benchmark's own grey frames stay as they were."""

from __future__ import annotations

import textwrap
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from tile_helpers import MINI_BENCHMARK, executed_outputs, make_mini_project
from workflow_helpers import snakemake
from plugin_helpers import install_plugin

from placebench.adapters import Input
from placebench.adapters.features import input_columns
from placebench.adapters.registry import make_adapter
from placebench.data.frametable import FrameTable, read_frame_table, write_frame_table
from placebench.pipeline import read_matches
from placebench.protocols.views import VIEWS, apply_view


def test_an_input_is_named_by_its_size_and_colour_and_the_benchmarks_frames_have_no_name():
    assert Input().name((64, 32)) is None and Input(64, 32).name((64, 32)) is None
    assert Input(128, 64, colour=True).name((64, 32)) == "128x64-rgb"
    assert Input(colour=True).name((64, 32)) == "64x32-rgb"
    assert Input.from_name("128x64-rgb") == Input(128, 64, True)
    assert Input.from_name("32x16-grey") == Input(32, 16, False)
    for bad in ("128x64", "rgb", "0x-1-rgb"):
        with pytest.raises(ValueError, match="not an input name"):
            Input.from_name(bad)
    with pytest.raises(ValueError, match="both width and height"):
        Input(width=128)


def test_a_source_resolution_input_keeps_the_aspect_and_clamps_the_width():
    declared = Input(source_widths=(320, 640))
    assert declared.name((64, 32)) == "src320-640-grey"
    assert Input.from_name("src224-224-rgb") == Input(colour=True, source_widths=(224, 224))
    # by hand: 960x540 -> 640 wide, 540 * 640 / 960 = 360; 640x360 stays; 64x32 -> 320 wide, 160 high;
    # 848x480 -> 640 wide, 480 * 640 / 848 = 362.26 -> 362
    assert declared.source_size((960, 540)) == (640, 360)
    assert declared.source_size((640, 360)) == (640, 360)
    assert declared.source_size((64, 32)) == (320, 160)
    assert declared.source_size((848, 480)) == (640, 362)
    assert declared.source_size((500, 300)) == (500, 300)
    # before the source is read, the smallest the input can be, at the frames' aspect
    assert declared.size((64, 32)) == (320, 160)
    for bad in ({"source_widths": (640, 320)}, {"source_widths": (0, 10)}, {"width": 5, "height": 5, "source_widths": (5, 5)}):
        with pytest.raises(ValueError, match="source_widths"):
            Input(**bad)
    with pytest.raises(ValueError, match="not an input name"):
        Input.from_name("src640-320-grey")


def test_a_source_resolution_input_of_an_image_folder_is_extracted_at_its_own_aspect(tmp_path):
    import cv2

    from placebench.pipeline import extract_traversal
    from placebench.protocols.benchmark import load_benchmark

    folder = tmp_path / "data" / "walk"
    folder.mkdir(parents=True)
    rng = np.random.default_rng(2)
    for i in range(3):
        cv2.imwrite(str(folder / f"Image{i:03d}.png"), rng.integers(0, 256, (90, 200, 3), dtype=np.uint8))
    definition = tmp_path / "walk.yaml"
    definition.write_text(textwrap.dedent("""
        name: walk
        title: A walk
        dataset: walk
        traversals: {a: {images: walk}, b: {images: walk}}
        ground_truth: {kind: frame_sync, tolerance_frames: 0}
        protocols: {p: {kind: season_pairs, pairs: [[a, b]], ranked: true}}
        adapters: [sad]
    """))
    bench = load_benchmark(definition)
    extract_traversal(bench, "a", "all", data_dir=tmp_path / "data", out=tmp_path / "a.parquet", input="src320-640-rgb")
    table = read_frame_table(tmp_path / "a.parquet")
    # 200x90 is upsampled to the smallest width, 320, and 90 * 320 / 200 = 144 rows; the recipe says so
    assert table.images.shape == (3, 144, 320, 3)
    assert table.recipe["original_size"] == [200, 90] and table.recipe["resize"]["to"] == [320, 144]


def test_windows_are_cut_at_the_same_places_of_a_wider_input():
    # crop48-s4 keeps database columns 8..55 and query columns 12..59 of 64: of 128, 16..111 and 24..119
    assert input_columns((8, 56), width=64, input_width=128) == (16, 112)
    assert input_columns((12, 60), width=64, input_width=128) == (24, 120)
    assert input_columns((26, 64), width=64, input_width=96) == (39, 96)
    assert input_columns(None, width=64, input_width=128) is None
    assert input_columns((8, 56), width=64, input_width=64) == (8, 56)


def test_a_colour_frame_table_keeps_its_rgb_pixels_and_a_grey_one_its_bytes(tmp_path):
    rng = np.random.default_rng(4)
    colour = rng.integers(0, 256, (5, 8, 12, 3), dtype=np.uint8)
    table = FrameTable(colour, np.arange(5), np.arange(5.0), np.array(["s"] * 5, dtype=object), {"source": "x"})
    write_frame_table(table, tmp_path / "rgb.parquet")
    back = read_frame_table(tmp_path / "rgb.parquet")
    assert back.images.shape == (5, 8, 12, 3) and np.array_equal(back.images, colour)
    grey = FrameTable(colour[..., 0].copy(), np.arange(5), np.arange(5.0), np.array(["s"] * 5, dtype=object))
    write_frame_table(grey, tmp_path / "grey.parquet")
    import pyarrow.parquet as pq

    meta = pq.read_schema(tmp_path / "grey.parquet").metadata[b"placebench"]
    assert b"channels" not in meta and pq.read_schema(tmp_path / "grey.parquet").field("pixels").type.byte_width == 96


COLOUR_ADAPTER = textwrap.dedent('''
    """Means of 16x16 colour blocks; records the shape of every image set it describes in $SHAPES_FILE."""
    import os
    from dataclasses import dataclass

    import numpy as np
    from scipy.spatial.distance import cdist

    from placebench.adapters import DescriptorAdapter, Input


    @dataclass(frozen=True)
    class ColourParams:
        block: int = 16


    class ColourBlocks(DescriptorAdapter):
        name, label, Params, variants = "colourblocks", "Colour blocks", ColourParams, {"colourblocks": {}}
        input = Input(128, 64, colour=True)

        def describe(self, images):
            with open(os.environ["SHAPES_FILE"], "a") as log:
                log.write(" ".join(map(str, images.shape[1:])) + "\\n")
            b = self.params.block
            n, h, w, c = images.shape
            cut = images[:, : h - h % b, : w - w % b].astype(np.float32)
            return cut.reshape(n, h // b, b, w // b, b, c).mean(axis=(2, 4)).reshape(n, -1)

        def compare(self, db_features, query_features, *, n_db):
            return cdist(db_features, query_features, metric="cityblock").astype(np.float32)
''')


def install_colour_adapter(site: Path, shapes: Path) -> dict[str, str]:
    env = install_plugin(site, "colourvpr", COLOUR_ADAPTER, package=True,
                         entry_points={"placebench.adapters": {"colourblocks": "colourvpr:ColourBlocks"}})
    return {**env, "SHAPES_FILE": str(shapes)}


def test_the_colour_adapter_passes_the_contract_kit_on_colour_images_of_its_size(tmp_path, monkeypatch):
    from placebench.adapters.testing import check_adapter, contract_image_sets

    install_colour_adapter(tmp_path / "site", tmp_path / "shapes.txt")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.setenv("SHAPES_FILE", str(tmp_path / "shapes.txt"))
    import colourvpr

    check_adapter(colourvpr.ColourBlocks)
    assert [db.shape[1:] for db, _, _ in contract_image_sets(cls=colourvpr.ColourBlocks)] == [(64, 128, 3), (64, 96, 3)]
    assert set((tmp_path / "shapes.txt").read_text().split("\n")) - {""} <= {"64 128 3", "64 96 3"}


def test_a_run_extracts_each_traversals_frames_once_per_input_and_describes_the_declared_input(
        embedded_mini_dataset, tmp_path):
    benchmark = {**MINI_BENCHMARK, "adapters": ["colourblocks", "seq(colourblocks)", "sad"]}
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=4096, benchmark=benchmark)
    shapes = tmp_path / "shapes.txt"
    result = snakemake(root, "all", env=install_colour_adapter(tmp_path / "site", shapes))
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    used = [("summer", "1fps"), ("winter", "1fps"), ("summer", "12fps")]
    assert sorted(executed_outputs(output, "frames")) == sorted(f"results/frames/mini/{t}/{r}.parquet" for t, r in used)
    assert sorted(executed_outputs(output, "frames_input")) == sorted(
        f"results/frames/mini/{t}/{r}-128x64-rgb.parquet" for t, r in used)
    for traversal, rate in used:
        grey = read_frame_table(root / "results" / "frames" / "mini" / traversal / f"{rate}.parquet")
        colour = read_frame_table(root / "results" / "frames" / "mini" / traversal / f"{rate}-128x64-rgb.parquet")
        assert grey.images.shape[1:] == (32, 64) and colour.images.shape[1:] == (64, 128, 3)
        assert np.array_equal(grey.frame_index, colour.frame_index)
    # of 128 columns the views keep 128 (full), 96 (the crops) and 76 (offset40); at 1 fps summer is
    # a database (3 windows), winter a query (7); at 12 fps summer is both sides of the split (8)
    calls = Counter(shapes.read_text().splitlines())
    assert calls == {"64 128 3": 3, "64 96 3": 1 + 5 + 5, "64 76 3": 1 + 1 + 2}, calls
    # the other adapters see the benchmark's grey frames as before: SAD's matches are its match on the case
    case = root / "results" / "cases" / "mini" / "seasons" / "summer-winter"
    db, query = read_frame_table(case / "db.parquet").images, read_frame_table(case / "query.parquet").images
    sad = make_adapter("sad")
    for view in ("full", "crop48-s4", "offset40"):
        expected = sad.match(*apply_view(db, query, view))
        found = read_matches(root / "results" / "matches" / "mini" / "seasons" / "summer-winter" / "sad" / f"{view}.parquet")
        assert np.array_equal(found.matched_db_index, expected.matched_db_index)
        assert np.array_equal(found.score, expected.score)
    listed = root / "results" / "matches" / "mini" / "seasons" / "summer-winter"
    assert len(list((listed / "colourblocks").glob("*.parquet"))) == len(VIEWS)
