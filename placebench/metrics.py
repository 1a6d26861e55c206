"""Place-recognition metrics, each defined once. See docs/metrics.md for the definitions in words.

Conventions: a query's match is *correct* when the ground truth lists the matched database
position among the query's true matches. A query is *positive* when it has at least one true
match. Scores are "lower is more confident"; a threshold ``t`` accepts every matched query whose
score is ``<= t``. Queries without a match (index -1) are never accepted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placebench.adapters import Matches
from placebench.groundtruth import GroundTruth


@dataclass(frozen=True)
class PRCurve:
    """Precision and recall at every distinct score threshold, from most to least confident.

    Attributes
    ----------
    threshold : ndarray of float64, shape (k,)
        Score thresholds, increasing; point i accepts every match with score <= threshold[i].
    precision : ndarray of float64, shape (k,)
    recall : ndarray of float64, shape (k,)
    n_positive : int
        Number of queries with at least one true match (the recall denominator).
    """

    threshold: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    n_positive: int


def correct_matches(matches: Matches, gt: GroundTruth) -> np.ndarray:
    """Boolean array (m,): True where the query's match is one of its true matches."""
    queries = np.arange(len(matches), dtype=np.int64)
    return np.asarray(gt.is_correct(queries, matches.matched_db_index), dtype=bool)


def pr_curve(matches: Matches, gt: GroundTruth) -> PRCurve:
    """Precision-recall curve from sweeping a threshold over the match scores.

    Precision = correct accepted / accepted; recall = correct accepted / positive queries.
    Queries with equal scores are accepted together (one point per distinct score).
    """
    correct = correct_matches(matches, gt)
    n_positive = int(np.count_nonzero(gt.has_true_match()))
    matched = matches.matched_db_index >= 0
    scores = matches.score[matched]
    hits = correct[matched]
    order = np.argsort(scores, kind="stable")
    scores, hits = scores[order], hits[order]
    if len(scores) == 0:
        empty = np.zeros(0, dtype=np.float64)
        return PRCurve(empty, empty, empty, n_positive)
    last_of_group = np.r_[scores[1:] != scores[:-1], True]
    accepted = np.arange(1, len(scores) + 1, dtype=np.float64)[last_of_group]
    true_pos = np.cumsum(hits, dtype=np.float64)[last_of_group]
    recall = true_pos / n_positive if n_positive else np.zeros_like(true_pos)
    return PRCurve(
        threshold=scores[last_of_group].astype(np.float64),
        precision=true_pos / accepted,
        recall=recall,
        n_positive=n_positive,
    )


def auc_pr(curve: PRCurve) -> float:
    """Area under the PR curve by step integration (average precision): sum of (R_i - R_{i-1}) * P_i, R_0 = 0."""
    if len(curve.recall) == 0:
        return 0.0
    recall_steps = np.diff(np.r_[0.0, curve.recall])
    return float(np.sum(recall_steps * curve.precision))


def recall_at_full_precision(curve: PRCurve) -> float:
    """Highest recall among the thresholds whose precision is exactly 1 (0 if none)."""
    perfect = curve.precision == 1.0
    return float(curve.recall[perfect].max()) if np.any(perfect) else 0.0


def f1_max(curve: PRCurve) -> float:
    """Maximum over thresholds of the harmonic mean of precision and recall (0 if no point has P + R > 0)."""
    total = curve.precision + curve.recall
    with np.errstate(invalid="ignore", divide="ignore"):
        f1 = np.where(total > 0, 2 * curve.precision * curve.recall / total, 0.0)
    return float(f1.max()) if len(f1) else 0.0


def extended_precision(curve: PRCurve) -> float:
    """Extended precision (Ferrarini et al. 2020): (P at the most confident threshold + R at 100% precision) / 2."""
    if len(curve.precision) == 0:
        return 0.0
    return float((curve.precision[0] + recall_at_full_precision(curve)) / 2)


def recall_at_1(matches: Matches, gt: GroundTruth) -> float:
    """Correct matches / positive queries, every match accepted."""
    n_positive = int(np.count_nonzero(gt.has_true_match()))
    return float(np.count_nonzero(correct_matches(matches, gt)) / n_positive) if n_positive else 0.0


def match_accuracy(matches: Matches, gt: GroundTruth) -> float:
    """Correct matches / matched queries (the OpenSeqSLAM yardstick: fraction of made matches that are right)."""
    matched = int(np.count_nonzero(matches.matched_db_index >= 0))
    return float(np.count_nonzero(correct_matches(matches, gt)) / matched) if matched else 0.0


def top_n_candidates(distances: np.ndarray, *, n: int) -> np.ndarray:
    """The n most similar database rows per query column, most similar first (ties: lower row first).

    Parameters
    ----------
    distances : ndarray, shape (n_db, m); lower is more similar.

    Returns
    -------
    ndarray of int64, shape (m, n).
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    order = np.argsort(distances, axis=0, kind="stable")[:n]
    return order.T.astype(np.int64)


def recall_at_n(distances: np.ndarray, gt: GroundTruth, *, n: int) -> float:
    """Positive queries with a true match among their top-n candidates / positive queries."""
    candidates = top_n_candidates(distances, n=n)
    queries = np.repeat(np.arange(candidates.shape[0], dtype=np.int64), candidates.shape[1])
    hit = np.asarray(gt.is_correct(queries, candidates.ravel()), dtype=bool).reshape(candidates.shape)
    n_positive = int(np.count_nonzero(gt.has_true_match()))
    return float(np.count_nonzero(hit.any(axis=1)) / n_positive) if n_positive else 0.0


def top_n_within_d(candidates: np.ndarray, true_db: np.ndarray, *, d: int) -> float:
    """Lowry and Andreasson's rule: a query is correct when one of its top-N candidates lies within
    ``d`` positions of its true database match. Returns the fraction of queries with a true match
    (``true_db >= 0``) that are correct.

    Parameters
    ----------
    candidates : ndarray of int64, shape (m, N); -1 entries never count.
    true_db : ndarray of int64, shape (m,); -1 where a query has no true match (not counted).
    """
    candidates = np.asarray(candidates, dtype=np.int64)
    true_db = np.asarray(true_db, dtype=np.int64)
    if candidates.ndim != 2 or candidates.shape[0] != true_db.shape[0]:
        raise ValueError("candidates must have shape (m, N) with m = len(true_db)")
    has_truth = true_db >= 0
    near = (np.abs(candidates - true_db[:, None]) <= d) & (candidates >= 0)
    correct = near.any(axis=1) & has_truth
    total = int(np.count_nonzero(has_truth))
    return float(np.count_nonzero(correct) / total) if total else 0.0


def top1_within_d(matches: Matches, gt: GroundTruth, *, d: int = 2) -> float:
    """Top-N-within-D with N = 1 for an adapter's own matches: a query is correct when its match lies
    within ``d`` positions of one of its true matches. Fraction of positive queries that are correct."""
    matched = matches.matched_db_index
    gap = np.abs(matched[gt.query_pos] - gt.db_pos)
    near = np.zeros(gt.n_query, dtype=bool)
    near[gt.query_pos[(gap <= d) & (matched[gt.query_pos] >= 0)]] = True
    n_positive = int(np.count_nonzero(gt.has_true_match()))
    return float(np.count_nonzero(near) / n_positive) if n_positive else 0.0


def summarise(matches: Matches, gt: GroundTruth) -> dict[str, float]:
    """Every scalar metric of one run, by name."""
    curve = pr_curve(matches, gt)
    return {
        "auc_pr": auc_pr(curve),
        "recall_at_100_precision": recall_at_full_precision(curve),
        "f1_max": f1_max(curve),
        "extended_precision": extended_precision(curve),
        "recall_at_1": recall_at_1(matches, gt),
        "match_accuracy": match_accuracy(matches, gt),
        "top1_within_2": top1_within_d(matches, gt, d=2),
        "n_queries": float(len(matches)),
        "n_positive": float(curve.n_positive),
        "n_matched": float(np.count_nonzero(matches.matched_db_index >= 0)),
    }
