"""Ground truth by position and by frame synchronisation, with hand-computed cases."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from placebench.errors import InputError
from placebench.truth.groundtruth import (
    GroundTruth,
    by_frame_sync,
    by_position,
    from_pairs,
    read_ground_truth,
    write_ground_truth,
)

NAN = np.nan


def pairs(gt: GroundTruth) -> list[tuple[int, int]]:
    return list(zip(gt.query_pos.tolist(), gt.db_pos.tolist(), strict=True))


# --- by position ------------------------------------------------------------------------------


def test_radius_boundary_is_inclusive() -> None:
    db = np.array([[3.0, 4.0], [0.0, 5.000001], [-5.0, 0.0], [0.0, 0.0]])
    query = np.array([[0.0, 0.0]])
    gt = by_position(db, query, radius_m=5.0)
    # (3, 4) and (-5, 0) are exactly 5 m away: in; 5.000001 m: out
    assert pairs(gt) == [(0, 0), (0, 2), (0, 3)]
    assert by_position(db, query, radius_m=4.999999).true_matches(0).tolist() == [3]
    assert by_position(db, query, radius_m=0.0).true_matches(0).tolist() == [3]


def test_boundary_holds_far_from_the_origin() -> None:
    # points on a 7.3 m circle around a centre 400 km away: all exactly on the boundary up to rounding
    centre = np.array([400_000.0, -250_000.0])
    angles = np.linspace(0, 2 * np.pi, 360, endpoint=False)
    ring = centre + 7.3 * np.column_stack([np.cos(angles), np.sin(angles)])
    expected = np.hypot(*(ring - centre).T) <= 7.3
    gt = by_position(ring, centre[None, :], radius_m=7.3)
    np.testing.assert_array_equal(np.isin(np.arange(360), gt.true_matches(0)), expected)


def test_frames_without_position_never_match_and_are_counted() -> None:
    db = np.array([[0.0, 0.0], [NAN, NAN], [1.0, 0.0], [NAN, 1.0]])
    query = np.array([[0.0, 0.5], [NAN, NAN], [10.0, 10.0], [1.0, 0.0]])
    gt = by_position(db, query, radius_m=1.5)
    assert pairs(gt) == [(0, 0), (0, 2), (3, 0), (3, 2)]
    np.testing.assert_array_equal(gt.has_true_match(), [True, False, False, True])
    assert gt.counts == {
        "db_without_position": 2,
        "query_without_position": 1,
        "pairs": 4,
        "queries_with_match": 2,
    }
    assert gt.kind == "position" and gt.tolerance["radius_m"] == 1.5
    assert (gt.n_db, gt.n_query) == (4, 4)


def test_by_position_equals_brute_force() -> None:
    rng = np.random.default_rng(7)
    db = rng.uniform(0, 100, size=(300, 2))
    query = rng.uniform(0, 100, size=(120, 2))
    db[rng.choice(300, 20, replace=False)] = NAN
    distances = np.hypot(query[:, None, 0] - db[None, :, 0], query[:, None, 1] - db[None, :, 1])
    expected_q, expected_d = np.nonzero(distances <= 6.0)  # NaN compares False
    gt = by_position(db, query, radius_m=6.0)
    np.testing.assert_array_equal(gt.query_pos, expected_q)
    np.testing.assert_array_equal(gt.db_pos, expected_d)


def test_by_position_rejects_bad_shapes_and_radius() -> None:
    with pytest.raises(ValueError, match="shape"):
        by_position(np.zeros((3, 3)), np.zeros((2, 2)), radius_m=1.0)
    with pytest.raises(ValueError, match="radius_m"):
        by_position(np.zeros((3, 2)), np.zeros((2, 2)), radius_m=-1.0)


# --- by frame synchronisation -----------------------------------------------------------------


def test_frame_sync_at_the_ends() -> None:
    gt = by_frame_sync(np.arange(10), np.array([0, 9, 5, 12, 11]), tolerance_frames=2)
    assert gt.true_matches(0).tolist() == [0, 1, 2]  # nothing before the first frame
    assert gt.true_matches(1).tolist() == [7, 8, 9]  # nothing after the last
    assert gt.true_matches(2).tolist() == [3, 4, 5, 6, 7]
    assert gt.true_matches(3).tolist() == []  # 12 - 2 = 10 is past the database
    assert gt.true_matches(4).tolist() == [9]
    assert gt.tolerance["frames"] == 2 and gt.kind == "frame_sync"
    assert gt.counts == {"pairs": 12, "queries_with_match": 4}


def test_frame_sync_zero_tolerance_and_sparse_indices() -> None:
    # Nordland's 64x32 release keeps every 10th 1 fps frame: +-1 frame means the same frame
    db = np.array([40, 10, 30, 20])  # unsorted on purpose: positions refer to this order
    query = np.array([10, 20, 25, 40])
    gt = by_frame_sync(db, query, tolerance_frames=1)
    assert pairs(gt) == [(0, 1), (1, 3), (3, 0)]
    assert pairs(by_frame_sync(db, query, tolerance_frames=5)) == [(0, 1), (1, 3), (2, 2), (2, 3), (3, 0)]
    assert pairs(by_frame_sync(db, query, tolerance_frames=0)) == [(0, 1), (1, 3), (3, 0)]


def test_frame_sync_with_repeated_database_indices() -> None:
    gt = by_frame_sync(np.array([3, 3, 4]), np.array([3]), tolerance_frames=0)
    assert gt.true_matches(0).tolist() == [0, 1]


def test_frame_sync_rejects_bad_tolerance() -> None:
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="tolerance_frames"):
            by_frame_sync(np.arange(3), np.arange(3), tolerance_frames=bad)
    with pytest.raises(ValueError, match="integer"):
        by_frame_sync(np.array([0.5]), np.arange(3), tolerance_frames=1)


# --- queries on a ground truth ----------------------------------------------------------------


@pytest.fixture
def small() -> GroundTruth:
    return from_pairs([2, 0, 0, 2, 0], [1, 3, 0, 1, 3], n_db=4, n_query=3)


def test_from_pairs_sorts_and_merges_duplicates(small: GroundTruth) -> None:
    assert pairs(small) == [(0, 0), (0, 3), (2, 1)]
    assert small.query_pos.dtype == np.int64 and small.db_pos.dtype == np.int64
    assert small.counts == {"pairs": 3, "queries_with_match": 2}
    np.testing.assert_array_equal(small.has_true_match(), [True, False, True])


def test_is_correct_is_vectorised(small: GroundTruth) -> None:
    query = np.array([0, 0, 0, 1, 2, 2, 2])
    db = np.array([0, 1, 3, 0, 1, -1, 3])
    np.testing.assert_array_equal(small.is_correct(query, db), [True, False, True, False, True, False, False])
    # broadcasting: every database frame against query 0
    np.testing.assert_array_equal(small.is_correct(0, np.arange(4)), [True, False, False, True])
    # a 2-D matrix of proposals keeps its shape
    assert small.is_correct(np.zeros((2, 3), int), np.zeros((2, 3), int)).shape == (2, 3)
    with pytest.raises(ValueError, match="database positions"):
        small.is_correct([0], [4])
    with pytest.raises(ValueError, match="query positions"):
        small.is_correct([3], [0])


def test_true_matches(small: GroundTruth) -> None:
    assert small.true_matches(0).tolist() == [0, 3]
    assert small.true_matches(1).tolist() == []
    with pytest.raises(ValueError):
        small.true_matches(3)


def test_pairs_out_of_range_are_rejected() -> None:
    with pytest.raises(ValueError, match="db_pos"):
        from_pairs([0], [4], n_db=4, n_query=1)
    with pytest.raises(ValueError, match="query_pos"):
        from_pairs([-1], [0], n_db=4, n_query=1)


def test_empty_ground_truth() -> None:
    gt = from_pairs([], [], n_db=5, n_query=2)
    assert len(gt) == 0
    np.testing.assert_array_equal(gt.has_true_match(), [False, False])
    np.testing.assert_array_equal(gt.is_correct([0, 1], [0, -1]), [False, False])


# --- files ------------------------------------------------------------------------------------


def test_file_round_trip_is_byte_identical_and_states_its_tolerance(tmp_path: Path) -> None:
    gt = by_position(np.array([[0.0, 0.0], [NAN, NAN], [2.0, 0.0]]), np.array([[1.0, 0.0]]), radius_m=1.0)
    first, second = tmp_path / "a" / "gt.parquet", tmp_path / "b" / "gt.parquet"
    write_ground_truth(gt, first)
    write_ground_truth(by_position(np.array([[0.0, 0.0], [NAN, NAN], [2.0, 0.0]]), np.array([[1.0, 0.0]]), radius_m=1.0), second)
    assert first.read_bytes() == second.read_bytes()
    assert [p.name for p in first.parent.iterdir()] == ["gt.parquet"]  # no temporary left behind

    table = pq.read_table(first)
    assert table.column_names == ["query_pos", "db_pos"]
    assert table.schema.field("query_pos").type == pa.int64()
    meta = json.loads(table.schema.metadata[b"placebench"])
    assert meta["kind"] == "position"
    assert meta["tolerance"]["radius_m"] == 1.0
    assert meta["n_db"] == 3 and meta["n_query"] == 1
    assert meta["counts"]["db_without_position"] == 1

    back = read_ground_truth(first)
    assert pairs(back) == pairs(gt) == [(0, 0), (0, 2)]
    assert back.metadata() == gt.metadata()


def test_reading_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such ground-truth file"):
        read_ground_truth(tmp_path / "absent.parquet")

    garbage = tmp_path / "garbage.parquet"
    garbage.write_bytes(b"not parquet at all")
    with pytest.raises(InputError, match="not a readable ground-truth file"):
        read_ground_truth(garbage)

    bare = tmp_path / "bare.parquet"
    pq.write_table(pa.table({"query_pos": [0], "db_pos": [0]}), bare)
    with pytest.raises(InputError, match="no placebench ground-truth metadata"):
        read_ground_truth(bare)

    meta = {b"placebench": json.dumps({"kind": "pairs", "tolerance": {}, "n_db": 1, "n_query": 1, "counts": {},
                                      "reference_db": [-1], "unknown_queries": []}).encode()}
    outside = tmp_path / "outside.parquet"
    pq.write_table(pa.table({"query_pos": [0], "db_pos": [5]}).replace_schema_metadata(meta), outside)
    with pytest.raises(InputError, match="inconsistent ground truth") as info:
        read_ground_truth(outside)
    assert info.value.path == str(outside)


# --- the correct match and queries whose truth is unknown -------------------------------------


def test_reference_is_the_nearest_database_frame_by_position() -> None:
    # query 0 at x = 0.9: db 0 (x = 0) is 0.9 m away, db 2 (x = 1) 0.1 m: db 2 is *the* correct match
    db = np.array([[0.0, 0.0], [NAN, NAN], [1.0, 0.0], [5.0, 0.0]])
    query = np.array([[0.9, 0.0], [NAN, NAN], [20.0, 0.0]])
    gt = by_position(db, query, radius_m=1.5)
    np.testing.assert_array_equal(gt.reference_db, [2, -1, -1])
    # query 1 has no position: unknown; query 2 has one and no db frame nearby: known, no true match
    np.testing.assert_array_equal(gt.known(), [True, False, True])


def test_reference_is_the_frame_synchronised_counterpart() -> None:
    # Nordland's subset: frame indices 10 apart, tolerance 10 -> true matches are +-1 position
    index = np.arange(10, 110, 10)
    gt = by_frame_sync(index, index, tolerance_frames=10)
    assert gt.true_matches(4).tolist() == [3, 4, 5]
    np.testing.assert_array_equal(gt.reference_db, np.arange(10))
    # a query frame the database lacks: the true match with the nearest frame index (ties: lower position)
    partial = by_frame_sync(np.array([0, 2, 6]), np.array([4, 6, 9]), tolerance_frames=2)
    np.testing.assert_array_equal(partial.reference_db, [1, 2, -1])


def test_unknown_truth_and_reference_survive_the_file(tmp_path: Path) -> None:
    db = np.array([[0.0, 0.0], [1.0, 0.0]])
    query = np.array([[1.0, 0.0], [NAN, NAN]])
    gt = by_position(db, query, radius_m=2.0)
    write_ground_truth(gt, tmp_path / "gt.parquet")
    back = read_ground_truth(tmp_path / "gt.parquet")
    np.testing.assert_array_equal(back.reference_db, [1, -1])
    np.testing.assert_array_equal(back.known(), [True, False])


def test_inconsistent_reference_or_unknown_truth_is_refused() -> None:
    with pytest.raises(ValueError, match="not one of its true matches"):
        from_pairs([0], [0], n_db=3, n_query=1, reference_db=np.array([2]))
    with pytest.raises(ValueError, match="unknown cannot have true matches"):
        from_pairs([0], [0], n_db=3, n_query=1, query_known=np.array([False]))
