"""Benchmark definitions: schema, cross-references and the cases they expand to."""

from fractions import Fraction

import numpy as np
import pytest
import yaml

from placebench.errors import InputError
from placebench.protocols.benchmark import load_benchmark
from placebench.protocols.cases import alternate_split_positions, frames_of_fraction

BASE = {
    "name": "tiny",
    "title": "Tiny",
    "dataset": "tiny",
    "traversals": {
        "summer": {"video": "summer.mp4", "gps": "summer.csv"},
        "winter": {"video": "winter.mp4", "gps": "winter.csv"},
    },
    "ground_truth": {"kind": "position", "radius_m": 10},
    "protocols": {
        "seasons": {"kind": "season_pairs", "pairs": [["summer", "winter"], ["winter", "summer"]]},
        "alt": {"kind": "alternate_split", "traversal": "summer", "fps": 12, "step_s": 3, "offsets": ["1/6", "1/2"]},
    },
    "adapters": ["sad", "seq(sad)"],
}


def write(tmp_path, definition):
    path = tmp_path / "bench.yaml"
    path.write_text(yaml.safe_dump(definition, sort_keys=False))
    return path


def test_cases_and_names(tmp_path):
    bench = load_benchmark(write(tmp_path, BASE))
    names = [(c.protocol, c.pair, c.rate) for c in bench.cases()]
    assert names == [
        ("seasons", "summer-winter", "1fps"),
        ("seasons", "winter-summer", "1fps"),
        ("alt", "summer-o1of6", "12fps"),
        ("alt", "summer-o1of2", "12fps"),
    ]
    assert bench.adapter_outputs == ("sad", "seq-sad")
    assert bench.frame_rates("summer") == ["12fps", "1fps"]
    assert bench.ranked_protocol() == "seasons"
    assert bench.case("alt", "summer-o1of2").offset == Fraction(1, 2)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"protocols": {"s": {"kind": "season_pairs", "pairs": [["summer", "autumn"]]}}}, "unknown traversal 'autumn'"),
        ({"adapters": ["sad", "nosuchthing"]}, "unknown adapter 'nosuchthing'"),
        ({"adapters": ["sad", "sad"]}, "same adapter twice"),
        ({"ground_truth": {"kind": "position"}}, "needs radius_m"),
        ({"ground_truth": {"kind": "bogus"}}, "invalid benchmark definition at ground_truth/kind"),
        ({"name": "Bad Name"}, "invalid benchmark definition at name"),
        ({"protocols": {"s": {"kind": "season_pairs", "pairs": [["summer", "summer"]]}}},
         "pairs traversal 'summer' with itself"),
        ({"frames": {"width": 48, "height": 32}}, r"frames.width 48 is too narrow for view 'crop48-s0'"),
        ({"frames": {"width": 61, "height": 32}}, r"frames.width 61 is too narrow for view 'crop48-s6': its query crop takes columns 14..61"),
    ],
)
def test_bad_definitions_name_the_file(tmp_path, change, message):
    path = write(tmp_path, {**BASE, **change})
    with pytest.raises(InputError, match=message) as info:
        load_benchmark(path)
    assert str(path) in str(info.value)


def test_missing_definition(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_benchmark(tmp_path / "absent.yaml")


def test_alternate_split_positions():
    db, query = alternate_split_positions(100, step=36, offset=6)
    np.testing.assert_array_equal(db, [0, 36, 72])
    np.testing.assert_array_equal(query, [6, 42, 78])
    db, query = alternate_split_positions(78, step=36, offset=6)  # frame 78 does not exist
    np.testing.assert_array_equal(query, [6, 42])
    with pytest.raises(ValueError):
        alternate_split_positions(100, step=36, offset=36)


def test_offsets_must_be_whole_frames():
    assert frames_of_fraction(36, Fraction(5, 6), source="b.yaml") == 30
    with pytest.raises(InputError, match="12.5 frames"):
        frames_of_fraction(75, Fraction(1, 6), source="b.yaml")


IMAGES = {"db": {"images": "db"}, "query": {"images": "query"}}
IMAGE_PAIR = {"traversals": IMAGES, "protocols": {"p": {"kind": "season_pairs", "pairs": [["db", "query"]]}}}


@pytest.mark.parametrize(
    "ground_truth, message",
    [
        ({"kind": "position", "radius_m": 10, "soft_radius_m": 5},
         "soft_radius_m 5 is smaller than radius_m 10: the soft set must hold the hard one"),
        ({"kind": "position", "radius_m": 10, "soft_tolerance_frames": 2},
         "kind 'position' takes no soft_tolerance_frames \\(its soft tolerance is soft_radius_m\\)"),
        ({"kind": "pairs", "file": "gt.csv", "soft_radius_m": 30}, "kind 'pairs' takes no soft_radius_m"),
        ({"kind": "frame_sync", "tolerance_frames": 2, "soft_tolerance_frames": 1},
         "soft_tolerance_frames 1 is smaller than tolerance_frames 2"),
        ({"kind": "utm", "soft_radius_m": 20}, "soft_radius_m 20 is smaller than radius_m 25"),
    ],
)
def test_bad_soft_tolerances_name_the_file(tmp_path, ground_truth, message):
    traversals = BASE["traversals"] if ground_truth["kind"] == "position" else IMAGES
    path = write(tmp_path, {**BASE, **IMAGE_PAIR, "traversals": traversals, "ground_truth": ground_truth})
    with pytest.raises(InputError, match=message) as info:
        load_benchmark(path)
    assert str(path) in str(info.value)


def test_soft_truth_is_declared_by_a_soft_tolerance_or_a_file_that_has_one(tmp_path):
    def bench(ground_truth):
        return load_benchmark(write(tmp_path, {**BASE, **IMAGE_PAIR, "ground_truth": ground_truth}))

    assert not bench({"kind": "frame_sync", "tolerance_frames": 2}).has_soft_truth
    assert bench({"kind": "frame_sync", "tolerance_frames": 2, "soft_tolerance_frames": 2}).has_soft_truth
    assert bench({"kind": "pairs", "file": "GT.npz", "format": "vpr-tutorial"}).has_soft_truth
    assert not bench({"kind": "pairs", "file": "gt.npy", "format": "vpr-bench"}).has_soft_truth


def test_utm_ground_truth_reads_image_folders_in_name_order_within_25_m(tmp_path):
    bench = load_benchmark(write(tmp_path, {**BASE, **IMAGE_PAIR, "ground_truth": {"kind": "utm"}}))
    assert bench.ground_truth["radius_m"] == 25
    assert {spec["order"] for spec in bench.traversals.values()} == {"name"}
    path = write(tmp_path, {**BASE, "ground_truth": {"kind": "utm"}})
    with pytest.raises(InputError, match="traversal\\(s\\) summer, winter are not image folders") as info:
        load_benchmark(path)
    assert str(path) in str(info.value)


def test_sample_frames_are_at_the_rate_the_traversals_cases_use():
    from pathlib import Path

    definitions = Path(__file__).resolve().parents[1] / "benchmarks"
    embedded = load_benchmark(definitions / "embedded.yaml")
    # season pairs at 1 fps: every traversal is shown at the benchmark's own rate, but the training
    # traversal, which no case uses, is not shown
    assert {t: embedded.sample_rate(t) for t in embedded.traversals} == {
        "summer": "1fps", "winter": "1fps", "dusk": "1fps", "training": None}
    # one video split into alternate frames at its native rate: no 1 fps frames exist to show
    clip = load_benchmark(definitions / "gopro-clip.yaml")
    assert clip.frames["fps"] == 1
    assert [clip.sample_rate(t) for t in clip.traversals] == ["native"]


# -- views and view sets in the definition ----------------------------------------------------------

#: 128x64 frames with their own crop series: 96-column crops from column 16, the query shifted 0, 4, 8.
WIDE_VIEWS = {
    "frames": {"fps": 1, "width": 128, "height": 64},
    "views": {f"crop96-s{s}": {"db": [16, 112], "query": [16 + s, 112 + s]} for s in (0, 4, 8)},
    "view_sets": {"viewpoint": ["crop96-s0", "crop96-s4", "crop96-s8", "offset40"]},
}
HALVES = {"left-half": {"db": {"fraction": [0, 0.5]}, "query": {"fraction": [0, 0.5]}},
          "right-half": {"db": {"fraction": [0.5, 1]}, "query": {"fraction": [0.5, 1]}}}


def test_a_definition_without_views_gets_todays_views_for_every_protocol(tmp_path):
    bench = load_benchmark(write(tmp_path, BASE))
    today = ("full", "crop48-s0", "crop48-s1", "crop48-s2", "crop48-s4", "crop48-s6", "offset40")
    assert bench.view_names("seasons") == bench.view_names("alt") == bench.view_names() == today
    assert [v.name for v in bench.crop_series()] == list(today[1:6])
    assert bench.offset_view().query_columns == (26, 64)


def test_a_definition_declares_its_own_views_and_sets_and_each_protocol_its_sets(tmp_path):
    views = {**WIDE_VIEWS, "views": {**WIDE_VIEWS["views"], **HALVES},
             "view_sets": {**WIDE_VIEWS["view_sets"], "halves": ["left-half", "right-half"]}}
    protocols = {"seasons": {**BASE["protocols"]["seasons"], "ranked": True},
                 "alt": {**BASE["protocols"]["alt"], "view_sets": ["halves"]}}
    bench = load_benchmark(write(tmp_path, {**BASE, **views, "protocols": protocols}))
    assert bench.view_names("seasons") == ("full", "crop96-s0", "crop96-s4", "crop96-s8", "offset40",
                                           "left-half", "right-half")
    assert bench.view_names("alt") == ("full", "left-half", "right-half")
    assert [(v.name, v.shift) for v in bench.crop_series()] == [("crop96-s0", 0), ("crop96-s4", 4), ("crop96-s8", 8)]
    # 40 % of 128 = 51.2 -> 51: the database keeps columns 0..76, the query 51..127
    assert (bench.offset_view().db_columns, bench.offset_view().query_columns) == ((0, 77), (51, 128))
    assert bench.view("right-half").db_columns == (64, 128)


@pytest.mark.parametrize(
    "change, message",
    [
        # the 128-pixel crop series on 118-pixel frames: crop96-s8's query takes columns 24..119
        ({**WIDE_VIEWS, "frames": {"width": 118, "height": 64}},
         r"frames.width 118 is too narrow for view 'crop96-s8': its query crop takes columns 24..119"),
        ({"views": {"wide": {"db": [0, 80]}}, "view_sets": {"extra": ["wide"]}},
         r"frames.width 64 is too narrow for view 'wide': its database crop takes columns 0..79"),
        ({"views": {"empty": {"query": [10, 10]}}, "view_sets": {"extra": ["empty"]}},
         r"view 'empty': its query crop takes columns 10..9: no column at all"),
        ({"view_sets": {"extra": ["nosuchview"]}}, r"view set 'extra' names unknown view\(s\) nosuchview"),
        ({"protocols": {"s": {"kind": "season_pairs", "pairs": [["summer", "winter"]], "view_sets": ["extra"]}}},
         r"protocol 's' names unknown view set\(s\) extra"),
        ({"views": HALVES, "view_sets": {"halves": ["left-half", "right-half"]},
          "protocols": {"s": {"kind": "season_pairs", "ranked": True, "pairs": [["summer", "winter"]],
                              "view_sets": ["halves"]}}},
         r"protocol 's' ranks the leaderboard, so its view_sets must include 'viewpoint'"),
        ({"views": {"full": {"db": [0, 10]}}}, r"invalid benchmark definition at views"),
        ({"views": {"bad": {"db": [0, 10], "offset": 0.2}}}, r"invalid benchmark definition at views/bad"),
        ({"protocols": {"s": {"kind": "nosuch"}}},
         r"invalid benchmark definition at protocols/s/kind: unknown protocol kind 'nosuch'; known: "),
        ({"protocols": {"s": {"kind": "season_pairs", "pairs": "all", "stride": 2}}},
         r"invalid benchmark definition at protocols/s: Additional properties are not allowed \('stride'"),
        ({"ground_truth": {"kind": "position", "radius_m": -1}},
         r"invalid benchmark definition at ground_truth/radius_m"),
    ],
)
def test_views_and_kinds_that_do_not_fit_fail_at_load_naming_the_file(tmp_path, change, message):
    path = write(tmp_path, {**BASE, **change})
    with pytest.raises(InputError, match=message) as info:
        load_benchmark(path)
    assert info.value.path == str(path)
