"""Example matches as pictures: which queries are shown (from the ground truth), which frames each
picture shows, and what a definition or a case that cannot give them gets."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from fitted_plugin import registered_colour_pca
from workflow_helpers import TINY_BENCHMARK

from placebench.adapters import Input, Matches
from placebench.adapters.registry import registry
from placebench.cli import main
from placebench.data.frametable import FrameTable, read_frame_table, write_frame_table
from placebench.errors import InputError
from placebench.adapters.run import NOT_RUN, write_matches
from placebench.protocols.benchmark import load_benchmark
from placebench.reporting.examples import Example, choose_examples, example_figure, example_input, example_panels
from placebench.truth.groundtruth import from_pairs, write_ground_truth


def diagonal_truth(n_query: int = 8, n_db: int = 10, *, without: tuple[int, ...] = (7,)):
    """Query q's one true match is database frame q (its reference), except the queries ``without``."""
    queries = [q for q in range(n_query) if q not in without]
    reference = np.array([q if q in queries else -1 for q in range(n_query)])
    return from_pairs(np.array(queries), np.array(queries), n_db=n_db, n_query=n_query, kind="frame_sync",
                      tolerance={"tolerance_frames": 0}, reference_db=reference)


def matches_of(matched, score=None) -> Matches:
    matched = np.asarray(matched, np.int64)
    score = np.arange(len(matched), dtype=float) + 0.5 if score is None else np.asarray(score, float)
    return Matches(matched, np.where(matched >= 0, score, np.nan))


# queries 0, 2, 3, 5 are correct; 1, 4, 6 wrong; 7 has no true match
MATCHED = [0, 5, 2, 3, 9, 5, 1, 4]


def test_half_the_examples_are_correct_and_half_wrong_each_evenly_spaced_along_the_route():
    found = choose_examples(diagonal_truth(), matches_of(MATCHED), queries=4)
    # correct ones [0, 2, 3, 5]: picks at floor(1), floor(3) -> 2, 5; wrong [1, 4, 6]: floor(0.75), floor(2.25) -> 1, 6
    assert [(e.query, e.matched, e.true, e.correct) for e in found] == [
        (2, 2, 2, True), (5, 5, 5, True), (1, 5, 1, False), (6, 1, 6, False)]
    assert [e.score for e in found] == [2.5, 5.5, 1.5, 6.5]
    # one query: the correct group's middle, floor(0.5 * 4) = 2 -> query 3
    assert [e.query for e in choose_examples(diagonal_truth(), matches_of(MATCHED), queries=1)] == [3]


def test_a_case_with_fewer_queries_than_asked_shows_all_it_has_and_never_one_without_a_true_match():
    found = choose_examples(diagonal_truth(), matches_of(MATCHED), queries=12)
    assert [e.query for e in found] == [0, 2, 3, 5, 1, 4, 6]
    assert 7 not in [e.query for e in found]


def test_a_case_without_a_correct_match_shows_wrong_ones_and_one_without_a_true_match_shows_none():
    wrong = [9, 0, 0, 0, 0, 0, 0, 0]
    # the wrong group is queries 0..6: picks floor(0.875), floor(2.625), floor(4.375), floor(6.125)
    found = choose_examples(diagonal_truth(), matches_of(wrong), queries=4)
    assert [(e.query, e.correct) for e in found] == [(0, False), (2, False), (4, False), (6, False)]
    assert choose_examples(diagonal_truth(without=tuple(range(8))), matches_of(MATCHED), queries=4) == []


def test_without_a_reference_the_true_frame_is_the_true_match_nearest_the_matched_one():
    truth = from_pairs(np.array([0, 0, 1, 1]), np.array([3, 7, 3, 7]), n_db=9, n_query=2)
    found = choose_examples(truth, matches_of([6, -1]), queries=2)
    assert [(e.query, e.matched, e.true, e.correct) for e in found] == [(0, 6, 7, False), (1, -1, 3, False)]


def frame_table(path: Path, indices, *, value, colour: bool = True) -> Path:
    """A frame table whose frame i is filled with ``value(frame index)``."""
    shape = (8, 16, 3) if colour else (8, 16)
    images = np.stack([np.full(shape, value(i), np.uint8) for i in indices])
    n = len(indices)
    write_frame_table(FrameTable(images, np.asarray(indices, np.int64), np.arange(n, dtype=float),
                                 np.array(["x"] * n, dtype=object), recipe={"source": str(path)}), path)
    return path


def case_files(tmp_path: Path, *, truth=None, matched=MATCHED):
    """Traversals of frames 100..109 (database, frame i filled with (i - 100) * 20) and 200..209
    (query, (i - 200) * 20 + 5); the case's database side holds frames 100..109, its query side
    201..208; its ground truth and matches."""
    db_traversal = frame_table(tmp_path / "db_traversal.parquet", range(100, 110), value=lambda i: (i - 100) * 20)
    query_traversal = frame_table(tmp_path / "q_traversal.parquet", range(200, 210), value=lambda i: (i - 200) * 20 + 5)
    db = frame_table(tmp_path / "db.parquet", range(100, 110), value=lambda i: 0, colour=False)
    query = frame_table(tmp_path / "query.parquet", range(201, 209), value=lambda i: 0, colour=False)
    write_ground_truth(truth or diagonal_truth(), tmp_path / "gt.parquet")
    write_matches(matches_of(matched), tmp_path / "matches.parquet", metadata={})
    return {"db": db, "query": query, "gt": tmp_path / "gt.parquet", "matches": tmp_path / "matches.parquet",
            "frames": (db_traversal, query_traversal)}


def test_each_panel_shows_the_frames_of_its_query_match_and_true_match_by_frame_index(tmp_path):
    files = case_files(tmp_path)
    tables = tuple(read_frame_table(p) for p in files["frames"])
    panels = example_panels([Example(query=1, matched=5, true=1, score=1.5, correct=False),
                             Example(query=3, matched=-1, true=3, score=float("nan"), correct=False)],
                            db=files["db"], query=files["query"], frames=tables)
    # query side row 1 is frame 202 (value 2 * 20 + 5); database row 5 is frame 105, row 1 frame 101
    assert panels[0]["query"][1] == 202 and (panels[0]["query"][0] == 45).all()
    assert panels[0]["matched"][1] == 105 and (panels[0]["matched"][0] == 100).all()
    assert panels[0]["true"][1] == 101 and (panels[0]["true"][0] == 20).all()
    assert panels[0]["query"][0].shape == (8, 16, 3)
    assert panels[1]["matched"] == (None, None) and panels[1]["true"][1] == 103


def test_the_picture_is_deterministic_and_a_case_without_true_matches_gets_a_picture_saying_so(tmp_path):
    files = case_files(tmp_path)
    for name in ("a.png", "b.png"):
        example_figure("sad", **files, queries=4, out=tmp_path / name, title="summer-winter: SAD")
    first = (tmp_path / "a.png").read_bytes()
    assert first.startswith(b"\x89PNG") and first == (tmp_path / "b.png").read_bytes()
    (tmp_path / "empty").mkdir()
    empty = case_files(tmp_path / "empty", truth=diagonal_truth(without=tuple(range(8))))
    example_figure("sad", **empty, queries=4, out=tmp_path / "empty.png", title="no truth")
    assert (tmp_path / "empty.png").read_bytes().startswith(b"\x89PNG")
    assert (tmp_path / "empty.png").read_bytes() != first


def test_an_adapter_that_could_not_match_the_full_images_gets_a_picture_saying_so(tmp_path):
    files = case_files(tmp_path)
    write_matches(Matches(np.zeros(0, np.int64), np.zeros(0)), files["matches"],
                  metadata={"view": "full", NOT_RUN: "frames narrower than 72 pixels"})
    example_figure("sad", **files, queries=4, out=tmp_path / "not-run.png", title="summer-winter: SAD")
    example_figure("sad", **files, queries=4, out=tmp_path / "again.png", title="summer-winter: SAD")
    assert (tmp_path / "not-run.png").read_bytes() == (tmp_path / "again.png").read_bytes()
    assert (tmp_path / "not-run.png").read_bytes().startswith(b"\x89PNG")


def test_matches_that_do_not_fit_the_case_or_a_side_the_frames_lack_are_refused_naming_the_file(tmp_path):
    files = case_files(tmp_path, matched=MATCHED[:5])
    with pytest.raises(InputError, match=re.escape(f"{files['matches']}: holds 5 matches, the case has 8 queries")):
        example_figure("sad", **files, queries=4, out=tmp_path / "x.png", title="")
    files = case_files(tmp_path, matched=[0, 1, 2, 3, 4, 5, 6, 10])
    with pytest.raises(InputError, match=re.escape(f"{files['matches']}: matches database frame 10, the case has 10")):
        example_figure("sad", **files, queries=4, out=tmp_path / "x.png", title="")
    files = case_files(tmp_path)
    short = frame_table(tmp_path / "short.parquet", range(200, 205), value=lambda i: 0)
    with pytest.raises(InputError, match=re.escape(f"{files['query']}: holds 4 frames that {short} lacks (first: frame index 205)")):
        example_figure("sad", **{**files, "frames": (files["frames"][0], short)}, queries=4, out=tmp_path / "x.png",
                       title="")
    assert not (tmp_path / "x.png").exists()
    assert main(["example-matches", "sad", str(files["gt"]), str(files["matches"]), "--db", str(files["db"]),
                 "--query", str(files["query"]), "--frames", *map(str, files["frames"]), "--queries", "0",
                 "-o", str(tmp_path / "x.png")]) == 2
    assert not (tmp_path / "x.png").exists()


def definition(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({**TINY_BENCHMARK, **changes}, sort_keys=False))
    return path


def test_examples_name_adapters_of_the_benchmark_once_and_a_few_queries(tmp_path):
    bench = load_benchmark(definition(tmp_path, examples={"adapters": ["sad"]}))
    assert bench.examples == {"adapters": ["sad"], "queries": 4}
    assert load_benchmark(definition(tmp_path)).examples is None
    path = definition(tmp_path, examples={"adapters": ["hog"]})
    with pytest.raises(InputError, match=re.escape(f"{path}: examples names adapter(s) hog that are not in the "
                                                   "benchmark's adapters (seqslam, sad)")):
        load_benchmark(path)
    path = definition(tmp_path, examples={"adapters": ["sad", "sad"]})
    with pytest.raises(InputError, match=re.escape(f"{path}: examples lists the same adapter twice")):
        load_benchmark(path)
    for bad, where in (({"adapters": ["sad"], "queries": 13}, "examples/queries"),
                       ({"adapters": ["sad"], "queries": 0}, "examples/queries"),
                       ({"adapters": []}, "examples/adapters"), ({"queries": 2}, "examples")):
        path = definition(tmp_path, examples=bad)
        with pytest.raises(InputError, match=re.escape(f"{path}: invalid benchmark definition at {where}")):
            load_benchmark(path)


@pytest.fixture
def declared_inputs(tmp_path):
    """The colour PCA adapter (96x48 colour) registered in this process, beside grey variants of it
    at 96x48 and 128x64."""
    with registered_colour_pca(tmp_path / "site") as module:
        variants = registry().variants
        grey = type("GreyPCA", (module.ColourPCA,), {"name": "greypca", "input": Input(96, 48)})
        big = type("BigGreyPCA", (module.ColourPCA,), {"name": "biggrey", "input": Input(128, 64)})
        variants.update({"greypca": (grey, {}), "biggrey": (big, {})})
        try:
            yield
        finally:
            del variants["greypca"], variants["biggrey"]


def test_the_pictures_show_the_largest_declared_input_colour_before_grey(tmp_path, declared_inputs):
    def chosen(adapters):
        seasons = {"kind": "season_pairs", "ranked": True, "pairs": [["summer", "winter"]]}
        return example_input(load_benchmark(definition(tmp_path, adapters=adapters, protocols={"seasons": seasons},
                                                       training={"traversals": ["dusk"]})))

    assert chosen(["seqslam", "sad"]) is None  # the benchmark's 64x32 grey frames
    assert chosen(["sad", "greypca", "colourpca"]) == chosen(["colourpca", "greypca"]) == "96x48-rgb"
    assert chosen(["greypca", "seq(greypca)"]) == "96x48-grey"
    assert chosen(["colourpca", "biggrey"]) == "128x64-grey"
