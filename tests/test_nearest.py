"""The nearest search: the ranking of a query is the first K rows of a stable sort of its column."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from placebench.adapters import RANKING_DEPTH, nearest_matches, nearest_rows


def stable_ranking(distances: np.ndarray, depth: int) -> np.ndarray:
    """The definition: every column sorted, equal distances in row order, the first ``depth`` rows."""
    return np.argsort(distances, axis=0, kind="stable")[:depth].T


# small integers: many equal distances in every column, and at the K-th place
tied = st.integers(1, 70).flatmap(lambda n: st.integers(1, 12).flatmap(
    lambda m: arrays(np.float32, (n, m), elements=st.integers(0, 3).map(float))))


@settings(max_examples=300, deadline=None)
@given(distances=tied, depth=st.integers(1, 30))
def test_the_ranking_is_the_stable_sort_of_each_column_with_ties_in_row_order(distances, depth):
    found = nearest_matches(distances, depth=depth)
    expected = stable_ranking(distances, depth)
    assert found.ranking.dtype == np.int64 and found.ranking.shape == (distances.shape[1], min(depth, len(distances)))
    assert np.array_equal(found.ranking, expected)
    assert np.array_equal(found.matched_db_index, expected[:, 0])
    assert found.score.dtype == np.float64
    assert np.array_equal(found.score, distances[expected[:, 0], np.arange(distances.shape[1])])


def test_a_database_smaller_than_the_depth_is_ranked_whole():
    distances = np.array([[2, 0], [1, 0], [2, 5]], np.float32)
    found = nearest_matches(distances)
    # column 0: 1 (row 1), then the two 2s in row order; column 1: the two 0s in row order, then 5
    assert found.ranking.tolist() == [[1, 0, 2], [0, 1, 2]]
    assert found.score.tolist() == [1.0, 0.0]


def test_rows_under_the_bound_of_the_groups_are_all_searched():
    # k = 4 groups of rows by index modulo 4; group 0 (rows 0, 4, 8, ...) holds the 8 nearest rows,
    # the other groups' minima are 53, 52 and 51 (rows 97, 98, 99): the bound, 53, lets in far rows
    distances = np.arange(100, 0, -1, dtype=np.float32)[:, None] + 50
    distances[0:32:4] = 1.0
    distances[[12, 20]] = 0.5
    found = nearest_rows(np.tile(distances, (1, 3)), k=4)
    # 0.5 at rows 12 and 20, then the 1.0 rows in row order
    assert found.tolist() == [[12, 20, 0, 4]] * 3


def test_nan_distances_come_last_as_in_a_stable_sort():
    distances = np.full((30, 4), np.nan, np.float32)
    distances[[3, 7, 20], 0] = [2.0, 1.0, 2.0]
    distances[:, 1] = np.arange(30)
    distances[::3, 2] = 4.0
    distances[5, 3] = 0.0
    for k in (1, 4, RANKING_DEPTH, 30):  # groups of NaN only, for k of 4 or more
        assert np.array_equal(nearest_rows(distances, k=k), stable_ranking(distances, k))
    assert nearest_matches(distances).matched_db_index.tolist() == [7, 0, 0, 5]


def test_many_columns_on_parallel_threads_give_the_serial_ranking(monkeypatch):
    rng = np.random.default_rng(3)
    distances = rng.integers(0, 50, (3000, 700)).astype(np.float32)
    expected = stable_ranking(distances, RANKING_DEPTH)
    monkeypatch.setenv("PLACEBENCH_THREADS", "3")
    assert np.array_equal(nearest_matches(distances).ranking, expected)
    monkeypatch.setenv("PLACEBENCH_THREADS", "1")
    assert np.array_equal(nearest_matches(distances).ranking, expected)


def test_float64_and_integer_distances_keep_their_own_order():
    # 1 + 1e-12 is not 1 in float64: a search in float32 would tie them
    distances = np.array([[1 + 1e-12, 3], [1.0, 3]])
    assert nearest_matches(distances).ranking.tolist() == [[1, 0], [0, 1]]
    assert nearest_matches(np.array([[5, 2], [5, 1]], np.int32)).ranking.tolist() == [[0, 1], [1, 0]]


def test_an_empty_database_or_a_non_matrix_is_refused():
    with pytest.raises(ValueError, match="no database images"):
        nearest_matches(np.zeros((0, 3), np.float32))
    with pytest.raises(ValueError, match="matrix"):
        nearest_matches(np.zeros(3, np.float32))
    assert nearest_matches(np.zeros((4, 0), np.float32)).ranking.shape == (0, 4)
