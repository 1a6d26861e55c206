"""The fast SeqSLAM stages agree bit for bit with the plain-numpy reference of the specification,
on every kernel path and thread count, on awkward random inputs; and tiles of every stage,
computed on their own, assemble into exactly the whole."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from placebench.adapters.seqslam import (
    available_kernels,
    combine_minima,
    difference_matrix,
    enhance_contrast,
    enhance_rows,
    patch_normalise,
    reference,
    search_block,
    sequence_search,
    subtract_minimum,
)

# (database frames, query frames, height, width, seed): sizes that are not multiples of 8,
# n != m, fewer query frames than ds + 1, fewer database frames than ds.
SIZES = [
    (37, 29, 20, 30, 1),
    (23, 41, 32, 64, 2),
    (13, 9, 17, 23, 3),
    (5, 40, 12, 12, 4),
    (70, 70, 9, 70, 5),
]
SEARCH_PARAMS = [
    {"ds": 10, "vmin": 0.8, "vmax": 1.2, "Rwindow": 10},
    {"ds": 2, "vmin": 0.8, "vmax": 1.2, "Rwindow": 10},
    {"ds": 6, "vmin": 0.85, "vmax": 1.3, "Rwindow": 4},
    {"ds": 8, "vmin": 1.0, "vmax": 1.0, "Rwindow": 0},
    {"ds": 4, "vmin": 0.0, "vmax": 2.0, "Rwindow": 60},
]


@pytest.fixture(params=available_kernels())
def kernel(request, monkeypatch):
    monkeypatch.setenv("PLACEBENCH_KERNEL", request.param)
    return request.param


@pytest.fixture(params=["1", "2"])
def threads(request, monkeypatch):
    monkeypatch.setenv("PLACEBENCH_THREADS", request.param)
    return int(request.param)


def random_images(count: int, height: int, width: int, rng: np.random.Generator) -> np.ndarray:
    """Noise with flat regions (zero-variance tiles) and runs of a repeated frame (a run of 12 gives
    difference windows of zero variance, hence NaN in the enhanced matrix)."""
    images = rng.integers(0, 256, (count, height, width), dtype=np.uint8)
    images[:, : height // 2, : width // 3] = rng.integers(0, 256, (count, 1, 1), dtype=np.uint8)
    run = 12 if count > 20 else 3
    if count > run:
        images[1:run] = images[0]
    return images


def random_scores(n: int, m: int, rng: np.random.Generator) -> np.ndarray:
    """A non-negative float32 matrix with many exact ties and a few NaN."""
    dd = rng.integers(0, 6, (n, m)).astype(np.float32) * np.float32(0.375)
    dd[rng.random((n, m)) < 0.02] = np.nan
    return dd


def assert_same_matches(fast, expected_index, expected_ratio):
    np.testing.assert_array_equal(fast.matched_db_index, expected_index)
    assert np.array_equal(fast.score, expected_ratio, equal_nan=True)


def assert_search_matches_reference(dd, params, corrected):
    """The fast search equals the reference, except that it refuses an exclusion window as wide
    as the database (where the reference leaves most queries unmatched, silently)."""
    if params["Rwindow"] >= dd.shape[0]:
        with pytest.raises(ValueError, match=r"Rwindow = \d+ excludes"):
            sequence_search(dd, **params, velocity_corrected=corrected)
        return
    expected = reference.sequence_search(dd, **params, velocity_corrected=corrected)
    assert_same_matches(sequence_search(dd, **params, velocity_corrected=corrected), *expected)


@pytest.mark.parametrize("n, m, height, width, seed", SIZES)
def test_stages_match_reference(kernel, threads, n, m, height, width, seed):
    rng = np.random.default_rng(seed)
    db, query = random_images(n, height, width, rng), random_images(m, height, width, rng)
    for patch_size in (8, 5):
        for flat in (False, True):
            np.testing.assert_array_equal(
                patch_normalise(db, patch_size=patch_size, flat_to_127=flat),
                reference.patch_normalise(db, patch_size=patch_size, flat_to_127=flat),
            )
    pdb, pq = patch_normalise(db), patch_normalise(query)
    d = difference_matrix(pdb, pq, divisor=n)
    np.testing.assert_array_equal(d, reference.difference_matrix(pdb, pq))
    for R in (10, 2, 0):
        assert np.array_equal(enhance_contrast(d, R=R), reference.enhance_contrast(d, R=R), equal_nan=True)
    dd = enhance_contrast(d)
    for params in SEARCH_PARAMS:
        for corrected in (False, True):
            assert_search_matches_reference(dd, params, corrected)


@pytest.mark.parametrize("n, m, seed", [(41, 57, 7), (64, 16, 8), (30, 100, 9)])
def test_search_with_ties_and_nan_matches_reference(kernel, n, m, seed):
    dd = random_scores(n, m, np.random.default_rng(seed))
    for params in SEARCH_PARAMS:
        for corrected in (False, True):
            assert_search_matches_reference(dd, params, corrected)


def test_odd_ds_is_rounded_up_with_a_warning():
    dd = random_scores(40, 30, np.random.default_rng(3))
    with pytest.warns(UserWarning, match=r"ds = 5 is odd.*ds = 6"):
        odd = sequence_search(dd, ds=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        even = sequence_search(dd, ds=6)
    assert_same_matches(odd, even.matched_db_index, even.score)
    assert np.all(odd.matched_db_index[:3] == -1) and np.all(odd.matched_db_index[-3:] == -1)


def test_too_few_query_frames_leaves_every_query_unmatched():
    dd = random_scores(30, 10, np.random.default_rng(4))
    matches = sequence_search(dd, ds=10)
    assert np.all(matches.matched_db_index == -1) and np.all(np.isnan(matches.score))


@pytest.mark.parametrize("bad", [{"ds": 0}, {"ds": -2}, {"vmin": 1.3, "vmax": 1.2}, {"Rwindow": 3}, {"vmin": -0.5}])
def test_invalid_search_parameters_are_rejected(bad):
    with pytest.raises(ValueError):
        sequence_search(random_scores(20, 20, np.random.default_rng(5)), **bad)


def test_difference_blocks_assemble_exactly(kernel):
    rng = np.random.default_rng(11)
    db, query = random_images(45, 19, 27, rng), random_images(38, 19, 27, rng)
    whole = difference_matrix(db, query, divisor=len(db))
    assembled = np.full_like(whole, np.nan)
    for a, b in [(0, 7), (7, 30), (30, 45)]:
        for c, d in [(0, 13), (13, 14), (14, 38)]:
            difference_matrix(db[a:b], query[c:d], divisor=len(db), out=assembled[a:b, c:d])
    np.testing.assert_array_equal(assembled, whole)


def test_enhancement_blocks_with_halo_assemble_exactly(kernel):
    d = difference_matrix(*[random_images(k, 16, 24, np.random.default_rng(k)) for k in (53, 31)], divisor=53)
    whole = enhance_contrast(d)
    n, half = d.shape[0], 5
    blocks, minima = [], []
    for a, b in [(0, 4), (4, 20), (20, 21), (21, 53)]:
        lo, hi = max(0, a - half), min(n, b + half)
        block, minimum = enhance_rows(d[lo:hi], rows=(a, b), first_row=lo, n_rows=n)
        blocks.append(block)
        minima.append(minimum)
    tiled = np.vstack([subtract_minimum(block, combine_minima(minima)) for block in blocks])
    assert np.array_equal(tiled, whole, equal_nan=True)
    in_place = d.copy()
    assert enhance_contrast(in_place, out=in_place) is in_place
    assert np.array_equal(in_place, whole, equal_nan=True)


def test_enhancement_block_without_its_halo_is_refused():
    d = np.ones((30, 8), np.float32)
    with pytest.raises(ValueError):
        enhance_rows(d[10:20], rows=(10, 20), first_row=10, n_rows=30)


def test_search_blocks_with_halo_assemble_exactly(kernel):
    dd = enhance_contrast(difference_matrix(*[random_images(k, 8, 16, np.random.default_rng(k)) for k in (60, 75)], divisor=60))
    m, half = dd.shape[1], 5
    whole = sequence_search(dd)
    parts = []
    for a, b in [(0, 3), (3, 40), (40, 41), (41, 75)]:
        lo, hi = max(0, a - half), min(m, b + half)
        parts.append(search_block(dd[:, lo:hi], queries=(a, b), first_column=lo, n_queries=m))
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), whole.matched_db_index)
    assert np.array_equal(np.concatenate([p[1] for p in parts]), whole.score, equal_nan=True)


def test_uint8_wraparound_is_not_used():
    db = np.zeros((1, 8, 8), np.uint8)
    query = np.full((1, 8, 8), 200, np.uint8)
    assert difference_matrix(db, query)[0, 0] == difference_matrix(query, db)[0, 0] == 200 * 64
