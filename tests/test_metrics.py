"""Metrics against small hand-computed cases."""

import numpy as np
import pytest

from placebench.adapters import Matches, nearest_matches
from placebench.evaluation import metrics
from placebench.truth.groundtruth import GroundTruth, by_frame_sync, by_position, from_pairs


def gt_from(true: dict[int, list[int]], n_db: int, n_query: int) -> GroundTruth:
    pairs = sorted((q, d) for q, ds in true.items() for d in ds)
    return GroundTruth(
        n_db=n_db,
        n_query=n_query,
        query_pos=np.array([q for q, _ in pairs], dtype=np.int64),
        db_pos=np.array([d for _, d in pairs], dtype=np.int64),
        kind="given",
        tolerance={},
    )


def matches(index, score):
    return Matches(np.array(index, dtype=np.int64), np.array(score, dtype=np.float64))


# Five queries; query 4 has no true match. Sorted by score: q0 (ok), q1 (wrong), q2 (ok), q3 (unmatched), q4 (no truth).
GT = gt_from({0: [0], 1: [1], 2: [2, 3], 3: [3]}, n_db=5, n_query=5)
M = matches([0, 4, 3, -1, 2], [0.1, 0.2, 0.3, np.nan, 0.4])


def test_pr_curve_hand_computed():
    curve = metrics.pr_curve(M, GT)
    assert curve.n_positive == 4
    np.testing.assert_allclose(curve.threshold, [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(curve.precision, [1, 1 / 2, 2 / 3, 2 / 4])
    np.testing.assert_allclose(curve.recall, [1 / 4, 1 / 4, 2 / 4, 2 / 4])


def test_scalar_metrics_hand_computed():
    curve = metrics.pr_curve(M, GT)
    # steps: 0.25*1 + 0*0.5 + 0.25*(2/3) + 0*0.5
    assert metrics.auc_pr(curve) == pytest.approx(0.25 + 0.25 * 2 / 3)
    assert metrics.recall_at_full_precision(curve) == pytest.approx(0.25)
    # F1 at each point: 0.4, 1/3, 4/7, 0.5
    assert metrics.f1_max(curve) == pytest.approx(4 / 7)
    assert metrics.extended_precision(curve) == pytest.approx((1 + 0.25) / 2)
    assert metrics.recall_at_1(M, GT) == pytest.approx(2 / 4)
    assert metrics.match_accuracy(M, GT) == pytest.approx(2 / 4)


def test_ties_are_accepted_together():
    gt = gt_from({0: [0], 1: [1], 2: [2]}, n_db=3, n_query=3)
    tied = matches([0, 0, 2], [0.5, 0.5, 0.7])  # q1 is wrong and tied with q0
    curve = metrics.pr_curve(tied, gt)
    np.testing.assert_allclose(curve.precision, [1 / 2, 2 / 3])
    np.testing.assert_allclose(curve.recall, [1 / 3, 2 / 3])
    assert metrics.recall_at_full_precision(curve) == 0.0  # the tie spoils the first point


def test_first_match_wrong_gives_zero_recall_at_full_precision():
    gt = gt_from({0: [0], 1: [1]}, n_db=2, n_query=2)
    curve = metrics.pr_curve(matches([1, 1], [0.1, 0.2]), gt)
    assert metrics.recall_at_full_precision(curve) == 0.0
    assert metrics.auc_pr(curve) == pytest.approx(0.5 * 0.5)


def test_no_positive_queries():
    gt = gt_from({}, n_db=2, n_query=2)
    found = matches([0, 1], [0.1, 0.2])
    curve = metrics.pr_curve(found, gt)
    assert metrics.auc_pr(curve) == 0.0
    assert metrics.recall_at_1(found, gt) == 0.0
    assert metrics.match_accuracy(found, gt) == 0.0


def test_recall_at_n_and_top_candidates():
    distances = np.array(
        [[0.1, 0.9, 0.5],
         [0.2, 0.1, 0.5],
         [0.3, 0.2, 0.1]], dtype=np.float32)
    np.testing.assert_array_equal(metrics.top_n_candidates(distances, n=2), [[0, 1], [1, 2], [2, 0]])
    gt = gt_from({0: [1], 1: [0], 2: [2]}, n_db=3, n_query=3)
    assert metrics.recall_at_n(distances, gt, n=1) == pytest.approx(1 / 3)
    assert metrics.recall_at_n(distances, gt, n=2) == pytest.approx(2 / 3)
    assert metrics.recall_at_n(distances, gt, n=3) == pytest.approx(1.0)


def test_top_n_within_d():
    candidates = np.array([[10], [5], [0], [7]])
    true_db = np.array([12, 8, -1, 7])  # third query has no truth and is not counted
    assert metrics.top_n_within_d(candidates, true_db, d=2) == pytest.approx(2 / 3)
    assert metrics.top_n_within_d(candidates, true_db, d=3) == pytest.approx(1.0)
    assert metrics.top_n_within_d(candidates, true_db, d=0) == pytest.approx(1 / 3)


def test_top1_within_d_counts_from_the_correct_match():
    # docs/metrics.md, top-N within D: query 10 with true matches {9, 10, 11} (Nordland's +-1
    # position), its correct match 10 (the synchronised counterpart). Matched to 13 it is 3 from
    # the correct match: wrong at D = 2, though within 2 of the true match 11.
    index = np.arange(20)
    gt = by_frame_sync(index, index, tolerance_frames=1)
    assert gt.true_matches(10).tolist() == [9, 10, 11] and gt.reference_db[10] == 10
    at = np.full(20, -1)
    at[10] = 13
    found = matches(at, np.where(at >= 0, 0.5, np.nan))
    assert metrics.within_d_of(metrics.outcomes(found, gt).take(np.array([10]))) == 0.0
    assert metrics.top_n_within_d(np.array([[13]]), np.array([10]), d=2) == 0.0
    at[10] = 12
    found = matches(at, np.where(at >= 0, 0.5, np.nan))
    assert metrics.within_d_of(metrics.outcomes(found, gt).take(np.array([10]))) == 1.0


def test_top1_within_d_hand_computed():
    # four queries, correct matches 10, 20, 5 and none (query 3 has no true match)
    gt = from_pairs([0, 1, 1, 2], [10, 20, 21, 5], n_db=30, n_query=4, reference_db=np.array([10, 20, 5, -1]))
    found = matches([12, 18, -1, 0], [0.1, 0.2, np.nan, 0.3])
    # q0: |12 - 10| = 2 correct; q1: |18 - 20| = 2 correct; q2 unmatched: wrong; q3 not counted
    assert metrics.top1_within_d(found, gt, d=2) == pytest.approx(2 / 3)
    assert metrics.top1_within_d(found, gt, d=1) == 0.0


def test_top1_within_d_is_undefined_without_a_correct_match():
    gt = gt_from({0: [0, 1]}, n_db=3, n_query=1)  # explicit pairs name no single correct match
    assert np.isnan(metrics.top1_within_d(matches([0], [0.1]), gt, d=2))


def test_queries_with_unknown_truth_count_in_no_metric():
    # docs/metrics.md, unknown truth: query 1 has no position. Its match (score 0.05, the most
    # confident) would be a false positive if it counted; it must not.
    gt = from_pairs([0, 2], [0, 2], n_db=3, n_query=3, query_known=np.array([True, False, True]),
                    reference_db=np.array([0, -1, 2]))
    found = matches([0, 1, 1], [0.1, 0.05, 0.2])
    curve = metrics.pr_curve(found, gt)
    np.testing.assert_allclose(curve.threshold, [0.1, 0.2])
    np.testing.assert_allclose(curve.precision, [1.0, 0.5])
    np.testing.assert_allclose(curve.recall, [0.5, 0.5])
    summary = metrics.summarise(found, gt)
    assert summary["recall_at_100_precision"] == 0.5  # would be 0 with query 1 counted
    assert summary["match_accuracy"] == 0.5  # 1 correct of 2 matched known queries, not 1 of 3
    assert (summary["n_queries"], summary["n_unknown"], summary["n_matched"]) == (2, 1, 2)
    assert summary["top1_within_2"] == 1.0  # |1 - 2| <= 2 for query 2; query 1 not counted


def test_database_frames_without_position_are_never_truth():
    db = np.array([[0.0, 0.0], [np.nan, np.nan]])
    gt = by_position(db, np.array([[0.0, 0.0]]), radius_m=5.0)
    assert gt.true_matches(0).tolist() == [0]


def test_matched_query_with_nan_score_is_refused():
    # the PR curve once accepted it at its own NaN threshold: [0, 1] with [0.5, NaN] gave AUC 1
    with pytest.raises(ValueError, match="finite score; query 1"):
        matches([0, 1], [0.5, np.nan])
    with pytest.raises(ValueError, match="finite score"):
        matches([0], [np.inf])


def test_recall_at_n_from_the_ranking():
    # docs/metrics.md, recall@N: three queries ranked by a distance matrix (columns are queries)
    distances = np.array(
        [[0.1, 0.9, 0.5],
         [0.2, 0.1, 0.5],
         [0.3, 0.2, 0.1]], dtype=np.float32)
    found = nearest_matches(distances)
    np.testing.assert_array_equal(found.ranking, [[0, 1, 2], [1, 2, 0], [2, 0, 1]])
    gt = gt_from({0: [1], 1: [0], 2: [2]}, n_db=3, n_query=3)
    # q0's true match 1 is ranked 2nd, q1's true match 0 3rd, q2's true match 2 1st
    result = metrics.outcomes(found, gt)
    np.testing.assert_array_equal(result.first_true_rank, [2, 3, 1])
    assert metrics.recall_at_n_of(result, n=1) == pytest.approx(1 / 3)
    assert metrics.recall_at_n_of(result, n=2) == pytest.approx(2 / 3)
    assert metrics.recall_at_n_of(result, n=3) == 1.0
    assert np.isnan(metrics.recall_at_n_of(result, n=5))  # the ranking holds only 3


def test_recall_at_n_of_a_sequence_method_is_r_at_1_only():
    gt = gt_from({0: [0], 1: [1]}, n_db=2, n_query=2)
    summary = metrics.summarise(matches([0, 0], [0.1, 0.2]), gt)
    assert summary["recall_at_1"] == 0.5
    assert all(np.isnan(summary[f"recall_at_{n}"]) for n in (5, 10, 20))


def test_soft_only_match_is_neither_correct_nor_a_false_positive():
    # Four queries, hard truth q -> {q}, soft truth q -> {q-1, q, q+1}. Matches by score:
    # q0 -> 0 (hard: correct), q1 -> 2 (soft only), q2 -> 0 (wrong even softly), q3 -> 3 (correct).
    hard = gt_from({q: [q] for q in range(4)}, n_db=4, n_query=4)
    soft = gt_from({q: [d for d in (q - 1, q, q + 1) if 0 <= d < 4] for q in range(4)}, n_db=4, n_query=4)
    found = matches([0, 2, 0, 3], [0.1, 0.2, 0.3, 0.4])
    plain = metrics.pr_curve_of(metrics.outcomes(found, hard))
    # without soft truth q1 is a false positive: accepted 1, 2, 3, 4 with 1, 1, 1, 2 correct
    np.testing.assert_allclose(plain.precision, [1, 1 / 2, 1 / 3, 2 / 4])
    np.testing.assert_allclose(plain.recall, [1 / 4, 1 / 4, 1 / 4, 2 / 4])
    with_soft = metrics.pr_curve_of(metrics.outcomes(found, hard, soft=soft))
    # with it q1 is never accepted: accepted 1, 2, 3 (q0, q2, q3) with 1, 1, 2 correct; recall keeps 4 positives
    np.testing.assert_allclose(with_soft.threshold, [0.1, 0.3, 0.4])
    np.testing.assert_allclose(with_soft.precision, [1, 1 / 2, 2 / 3])
    np.testing.assert_allclose(with_soft.recall, [1 / 4, 1 / 4, 2 / 4])
    assert metrics.auc_pr(plain) == pytest.approx(0.25 + 0.25 * 2 / 4)
    assert metrics.auc_pr(with_soft) == pytest.approx(0.25 + 0.25 * 2 / 3)
    summary = metrics.summarise(found, hard, soft=soft)
    assert summary["match_accuracy"] == pytest.approx(2 / 3)
    assert summary["recall_at_1"] == pytest.approx(2 / 4)
    assert metrics.summarise(found, hard)["match_accuracy"] == pytest.approx(2 / 4)


def test_soft_truth_must_hold_the_hard_truth():
    hard = gt_from({0: [0], 1: [1]}, n_db=2, n_query=2)
    with pytest.raises(ValueError, match="every pair of the hard"):
        metrics.outcomes(matches([0, 1], [0.1, 0.2]), hard, soft=gt_from({0: [0]}, n_db=2, n_query=2))
