"""Descriptors computed elsewhere: exported and read back they give the matches of the adapter
that made them, under the sequence search and on the viewpoint test's crops too; a bad file is
refused with a message naming it."""

import numpy as np
import pytest

from placebench.adapters.descriptors import descriptor_path, image_set_digest, matches_path, write_descriptors
from placebench.adapters.registry import make_adapter
from placebench.adapters.testing import synthetic_route
from placebench.cli import matches_csv
from placebench.errors import InputError
from placebench.protocols.views import VIEWS, apply_view


@pytest.fixture
def route():
    db = synthetic_route(30, seed=4)
    noisy = db[3:28].astype(np.int16) + np.random.default_rng(5).integers(-4, 5, db[3:28].shape)
    return db, np.clip(noisy, 0, 255).astype(np.uint8)


def precomputed(folder):
    from placebench.algorithms.precomputed import Precomputed

    return Precomputed(folder=str(folder))


def assert_same_matches(a, b):
    np.testing.assert_array_equal(a.matched_db_index, b.matched_db_index)
    np.testing.assert_array_equal(a.score, b.score)
    if a.ranking is None:
        assert b.ranking is None
    else:
        np.testing.assert_array_equal(a.ranking, b.ranking)


@pytest.mark.parametrize("view", VIEWS)
def test_exported_hog_descriptors_give_hogs_matches(route, tmp_path, view):
    db, query = apply_view(*route, view)
    hog = make_adapter("hog")
    for images in (db, query):
        write_descriptors(hog.describe(images), tmp_path, images)
    assert_same_matches(hog.match(db, query), precomputed(tmp_path).match(db, query))


def test_exported_descriptors_under_the_sequence_search(route, tmp_path, monkeypatch):
    db, query = route
    hog = make_adapter("hog")
    for images in (db, query):
        write_descriptors(hog.describe(images), tmp_path, images)
    monkeypatch.setenv("PLACEBENCH_DESCRIPTORS", str(tmp_path))
    expected = make_adapter("seq(hog)").match(db, query)
    assert (expected.matched_db_index >= 0).any()
    assert_same_matches(expected, make_adapter("seq(precomputed)").match(db, query))


def test_the_digest_names_shape_and_pixels():
    images = np.zeros((2, 4, 6), np.uint8)
    assert image_set_digest(images) != image_set_digest(images.reshape(2, 6, 4))
    changed = images.copy()
    changed[1, 3, 5] = 1
    assert image_set_digest(images) != image_set_digest(changed)
    assert image_set_digest(images) == image_set_digest(images.copy())


@pytest.mark.parametrize("stored, message", [
    (np.zeros((5, 8), np.float32), r"shape \(5, 8\), expected \(6, D\)"),
    (np.zeros(6, np.float32), r"shape \(6,\), expected \(6, D\)"),
    (np.zeros((6, 8), np.int64), "descriptors are int64, expected one of float16, float32, float64"),
    (np.full((6, 8), np.nan, np.float32), "holds 48 non-finite values"),
    (np.array([[object()]] * 6, dtype=object), "not a plain .npy array"),
])
def test_a_bad_descriptor_file_is_refused(tmp_path, stored, message):
    images = synthetic_route(6, seed=1)
    path = write_descriptors(np.zeros((6, 8), np.float32), tmp_path, images)
    np.save(path, stored, allow_pickle=True)
    with pytest.raises(InputError, match=message) as info:
        precomputed(tmp_path).distance_matrix(images, images)
    assert str(path) in str(info.value)


def test_rows_are_found_image_by_image(tmp_path):
    # the workflow asks for blocks of a set (tiles, spot checks): each image's row is found by its digest
    images = synthetic_route(6, seed=1)
    descriptors = np.arange(12, dtype=np.float32).reshape(6, 2)
    write_descriptors(descriptors, tmp_path, images)
    from placebench.adapters.descriptors import read_descriptors

    np.testing.assert_array_equal(read_descriptors(tmp_path, images[[4, 1]]), descriptors[[4, 1]])


def test_missing_descriptors_and_mismatched_dimensions(tmp_path):
    db, query = synthetic_route(6, seed=1), synthetic_route(4, seed=2)
    with pytest.raises(InputError, match="no descriptors for 6 of 6 images 64x32") as info:
        precomputed(tmp_path).distance_matrix(db, query)
    assert str(tmp_path) in str(info.value)
    write_descriptors(np.zeros((6, 8), np.float32), tmp_path, db)
    write_descriptors(np.zeros((4, 9), np.float32), tmp_path, query)
    with pytest.raises(InputError, match="query descriptors have 9 dimensions, the database's 8"):
        precomputed(tmp_path).distance_matrix(db, query)
    descriptor_path(tmp_path, query).unlink()
    with pytest.raises(InputError, match="missing: the descriptors of the 4 images") as info:
        precomputed(tmp_path).distance_matrix(db, query)
    assert str(descriptor_path(tmp_path, query)) in str(info.value)


def precomputed_matches(folder):
    from placebench.algorithms.precomputed_matches import PrecomputedMatches

    return PrecomputedMatches(folder=str(folder))


@pytest.mark.parametrize("view", ["full", "offset40"])
def test_matches_written_as_placebench_match_does_are_read_back(route, tmp_path, view):
    db, query = apply_view(*route, view)
    expected = make_adapter("seqslam").match(db, query)  # leaves its first and last ds/2 queries unmatched
    assert (expected.matched_db_index < 0).any()
    matches_path(tmp_path, db, query).write_text(matches_csv(expected))
    found = precomputed_matches(tmp_path).match(db, query)
    np.testing.assert_array_equal(found.matched_db_index, expected.matched_db_index)
    np.testing.assert_array_equal(found.score, expected.score)


@pytest.mark.parametrize("text, message", [
    ("query_index,db_index,score\n", "expected the header query_index,matched_db_index,score"),
    ("query_index,matched_db_index,score\n0,1,0.5\n", r"one row per query, query_index 0..2 in order \(1 rows"),
    ("query_index,matched_db_index,score\n0,1,0.5\n2,1,0.5\n1,1,0.5\n", "in order"),
    ("query_index,matched_db_index,score\n0,1,0.5\n1,7,0.5\n2,1,0.5\n", "row 3: matched_db_index 7 is not a position"),
    ("query_index,matched_db_index,score\n0,1,0.5\n1,1.5,0.5\n2,1,0.5\n", "row 3: matched_db_index 1.5"),
    ("query_index,matched_db_index,score\n0,1,NaN\n1,1,0.5\n2,1,0.5\n", "row 2: a match needs a finite score"),
])
def test_a_bad_matches_file_is_refused(tmp_path, text, message):
    db, query = synthetic_route(4, seed=1), synthetic_route(3, seed=2)
    path = matches_path(tmp_path, db, query)
    path.write_text(text)
    with pytest.raises(InputError, match=message) as info:
        precomputed_matches(tmp_path).match(db, query)
    assert str(path) in str(info.value)
