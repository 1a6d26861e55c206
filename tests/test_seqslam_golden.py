"""SeqSLAM reproduces the original OpenSeqSLAM (run under Octave) on the shared Nordland data.

Stage by stage on the first 300 frames (bit for bit, on every kernel path this machine has), and
the match lists of 300 and 1,788 frames and of the crop-shift experiment (every query identical,
matched index and score to the 9 significant digits the golden files hold; a differing query is
printed with the margin between its two best starts).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from placebench.algorithms.seqslam import SeqSLAM
from placebench.data.images import read_image_folder
from placebench.adapters.seqslam import (
    available_kernels,
    difference_matrix,
    enhance_contrast,
    patch_normalise,
    sequence_search,
    velocity_offsets,
)

pytestmark = pytest.mark.shared

CROP_SHIFTS = (0, 1, 2, 4, 6)
#: Database crop of the viewpoint experiment: columns 9..56, all rows (1-based, inclusive).
DB_CROP = (9, 1, 56, 32)


@pytest.fixture(scope="module")
def nordland(shared_dir):
    root = shared_dir / "data" / "nordland-64x32"
    return read_image_folder(root / "summer").images, read_image_folder(root / "winter").images


@pytest.fixture(scope="module")
def golden(shared_dir):
    return shared_dir / "golden" / "openseqslam"


def same_score(ours: np.ndarray, theirs: np.ndarray) -> np.ndarray:
    """Equal to the 9 significant digits the golden files hold (NaN equals NaN)."""
    return np.array([f"{a:.9g}" == f"{b:.9g}" for a, b in zip(ours, theirs)])


def start_margin(dd: np.ndarray, q: int) -> str:
    """Why a query may differ: the relative gap between its two best trajectory starts."""
    n = dd.shape[0]
    padded = np.vstack([dd, np.full((1, dd.shape[1]), np.inf, np.float32)])
    offsets = velocity_offsets(ds=10, vmin=0.8, vmax=1.2)
    columns = q - 5 + np.arange(11)
    scores = np.array(
        [min(np.sum(padded[np.minimum(s + o, n), columns], dtype=np.float32) for o in offsets) for s in range(n + 1)]
    )
    first, second = np.argsort(scores, kind="stable")[:2]
    gap = (scores[second] - scores[first]) / scores[first]
    outside = np.abs(np.arange(n + 1) - first) > 5
    third = int(np.flatnonzero(outside)[np.nanargmin(scores[outside])])
    return (
        f"best starts {first} ({scores[first]:.9g}) and {second} ({scores[second]:.9g}): relative gap {gap:.2e}; "
        f"best outside the window {third} ({scores[third]:.9g})"
    )


def compare_to_golden(matches, golden_csv, db, query, label):
    expected = pd.read_csv(golden_csv)
    assert len(expected) == len(matches)
    index = expected["matched_db_index"].fillna(-1).to_numpy(np.int64)
    identical = (matches.matched_db_index == index) & same_score(matches.score, expected["score"].to_numpy())
    if not identical.all():
        dd = enhance_contrast(difference_matrix(patch_normalise(db), patch_normalise(query), divisor=len(db)))
    for q in np.flatnonzero(~identical):
        print(
            f"{label}: query {q} ours {matches.matched_db_index[q]} ({matches.score[q]:.9g}), "
            f"original {index[q]} ({expected['score'][q]:.9g}); {start_margin(dd, q)}"
        )
    print(f"{label}: {identical.mean():.4%} of {len(identical)} queries identical")
    assert identical.all(), f"{label}: {np.count_nonzero(~identical)} queries differ from the original"


@pytest.mark.parametrize("path", available_kernels())
def test_nordland_300_stages_are_bit_exact(nordland, golden, monkeypatch, path):
    monkeypatch.setenv("PLACEBENCH_KERNEL", path)
    folder = golden / "nordland-300"
    db, query = nordland[0][:300], nordland[1][:300]

    normalised_db, normalised_query = patch_normalise(db), patch_normalise(query)
    np.testing.assert_array_equal(normalised_db, np.load(folder / "patch_normalized_db.npy"))
    np.testing.assert_array_equal(normalised_query, np.load(folder / "patch_normalized_query.npy"))

    d = difference_matrix(normalised_db, normalised_query, divisor=len(db))
    expected_d = np.load(folder / "difference_matrix.npy")
    assert d.dtype == expected_d.dtype == np.float32
    np.testing.assert_array_equal(d, expected_d)

    dd = enhance_contrast(d)
    expected_dd = np.load(folder / "enhanced_difference_matrix.npy")
    assert np.array_equal(dd, expected_dd, equal_nan=True), f"{np.sum(dd != expected_dd)} enhanced values differ"

    matches = sequence_search(dd)
    compare_to_golden(matches, folder / "matches.csv", db, query, f"nordland-300 [{path}]")


def test_nordland_1788_matches(nordland, golden):
    db, query = nordland
    compare_to_golden(SeqSLAM().match(db, query), golden / "nordland-1788" / "matches.csv", db, query, "nordland-1788")


@pytest.mark.parametrize("shift", CROP_SHIFTS)
def test_nordland_crop48_shift_matches(shared_dir, golden, shift):
    root = shared_dir / "data" / "nordland-64x32"
    x1, y1, x2, y2 = DB_CROP
    db = read_image_folder(root / "summer", crop=DB_CROP).images
    query = read_image_folder(root / "winter", crop=(x1 + shift, y1, x2 + shift, y2)).images
    assert db.shape[1:] == query.shape[1:] == (32, 48)
    compare_to_golden(
        SeqSLAM().match(db, query), golden / "nordland-1788-crop48" / f"shift{shift}.csv", db, query, f"crop48 shift {shift}"
    )


def test_nordland_1788_matches_from_tiles_of_the_stages(nordland, golden):
    """The stages as the workflow runs them: features described once, compared by tiles of 500
    frames (the contrast and search halos cross tile borders), searched a column strip at a time."""
    from placebench.adapters.tiles import match_case, plan_tiles

    db, query = nordland
    tiled = match_case(SeqSLAM(), db, query, plan=plan_tiles(len(db), len(query), size=500), views=["full"])
    compare_to_golden(tiled["full"], golden / "nordland-1788" / "matches.csv", db, query, "nordland-1788 tiled")
