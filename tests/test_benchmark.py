"""Benchmark definitions: schema, cross-references and the cases they expand to."""

from fractions import Fraction

import numpy as np
import pytest
import yaml

from placebench.benchmark import load_benchmark
from placebench.cases import alternate_split_positions, frames_of_fraction
from placebench.errors import InputError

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
