"""Metrics against small hand-computed cases."""

import numpy as np
import pytest

from placebench import metrics
from placebench.adapters import Matches
from placebench.groundtruth import GroundTruth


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


def test_top1_within_d_uses_every_true_match():
    gt = gt_from({0: [10], 1: [3, 20], 2: [5], 3: []}, n_db=30, n_query=4)
    found = matches([12, 18, -1, 0], [0.1, 0.2, np.nan, 0.3])
    # q0: |12-10| = 2 ok; q1: |18-20| = 2 ok; q2 unmatched; q3 has no truth (not counted)
    assert metrics.top1_within_d(found, gt, d=2) == pytest.approx(2 / 3)
    assert metrics.top1_within_d(found, gt, d=1) == 0.0
