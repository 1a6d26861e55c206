"""Place-recognition metrics, each defined once. See docs/metrics.md for the definitions in words.

Conventions: a query's match is *correct* when the ground truth lists the matched database
position among the query's true matches. A query is *positive* when it has at least one true
match. Scores are "lower is more confident"; a threshold ``t`` accepts every matched query whose
score is ``<= t``. Queries without a match (index -1) are never accepted. A query whose truth is
unknown (:meth:`GroundTruth.known` is False, e.g. no GPS position) is left out of every metric.

Every metric is a function of the per-query :class:`Outcomes` of one run, so that the bootstrap
(:mod:`placebench.evaluation.stats`) computes exactly the same metric on resampled queries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from placebench.adapters import Matches
from placebench.truth.groundtruth import GroundTruth

#: The ranks N of recall@N; a single-image adapter's ranking holds this many candidates per query.
RECALL_NS = (1, 5, 10, 20)
#: D of Lowry and Andreasson's top-1-within-D (positions).
WITHIN_D = 2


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


@dataclass(frozen=True)
class Outcomes:
    """What one run did on each query, as far as any metric needs to know.

    Attributes (every one an ndarray of shape (m,))
    ----------
    known : bool, the query's truth is known (False: left out of every metric).
    positive : bool, the query has at least one true match.
    matched : bool, the adapter made a match.
    score : float64, the match's score, NaN where unmatched.
    correct : bool, the match is one of the query's true matches.
    has_reference : bool, the ground truth names *the* correct match of the query.
    within_d : bool, the match lies within ``d`` positions of that correct match.
    first_true_rank : int64, 1-based rank of the first true match in the adapter's ranking, 0
        where none of the ranking's ``depth`` candidates is a true match.
    depth : int, candidates ranked per query (1 for an adapter that makes one match per query).
    soft_only : bool or None, the match is in the soft ground truth but not the hard one: neither
        correct nor a false positive, it is left out of precision and match accuracy (None: no
        soft ground truth was given).
    """

    known: np.ndarray
    positive: np.ndarray
    matched: np.ndarray
    score: np.ndarray
    correct: np.ndarray
    has_reference: np.ndarray
    within_d: np.ndarray
    first_true_rank: np.ndarray
    depth: int
    soft_only: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.known)

    def take(self, queries: np.ndarray) -> "Outcomes":
        """The outcomes of ``queries`` (int positions, repeats allowed), in that order."""
        fields = ("known", "positive", "matched", "score", "correct", "has_reference", "within_d", "first_true_rank")
        soft_only = None if self.soft_only is None else self.soft_only[queries]
        return Outcomes(**{name: getattr(self, name)[queries] for name in fields}, depth=self.depth,
                        soft_only=soft_only)

    def judged(self) -> np.ndarray:
        """bool (m,): the query is known and its match, if any, is not soft-only (so it counts as
        correct or wrong)."""
        return self.known if self.soft_only is None else self.known & ~self.soft_only


def outcomes(matches: Matches, gt: GroundTruth, *, d: int = WITHIN_D, soft: GroundTruth | None = None) -> Outcomes:
    """Per-query outcomes of ``matches`` against ``gt``.

    The ranking is ``matches.ranking`` where the adapter gives one (a single-image adapter's
    nearest database frames), else the match alone (depth 1). ``soft`` (a superset of ``gt``'s
    pairs, e.g. the VPR tutorial's ``GTsoft``) marks the matches that are in it but not in ``gt``.
    """
    if len(matches) != gt.n_query:
        raise ValueError(f"{len(matches)} matches for {gt.n_query} queries")
    m = gt.n_query
    queries = np.arange(m, dtype=np.int64)
    matched_index = matches.matched_db_index
    correct = np.asarray(gt.is_correct(queries, matched_index), dtype=bool)
    ranking = matches.ranking if matches.ranking is not None else matched_index[:, None]
    hits = np.asarray(gt.is_correct(queries[:, None], ranking), dtype=bool)
    first = np.where(hits.any(axis=1), np.argmax(hits, axis=1) + 1, 0).astype(np.int64)
    reference = gt.reference_db
    near = (np.abs(matched_index - reference) <= d) & (matched_index >= 0) & (reference >= 0)
    soft_only = None
    if soft is not None:
        if (soft.n_db, soft.n_query) != (gt.n_db, gt.n_query):
            raise ValueError(f"soft ground truth is {soft.n_db} x {soft.n_query}, hard is {gt.n_db} x {gt.n_query}")
        if not soft.is_correct(gt.query_pos, gt.db_pos).all():
            raise ValueError("soft ground truth must hold every pair of the hard ground truth")
        soft_only = np.asarray(soft.is_correct(queries, matched_index), dtype=bool) & ~correct
    return Outcomes(
        known=gt.known(),
        positive=gt.has_true_match(),
        matched=matched_index >= 0,
        score=matches.score.astype(np.float64),
        correct=correct,
        has_reference=reference >= 0,
        within_d=near,
        first_true_rank=first,
        depth=int(ranking.shape[1]),
        soft_only=soft_only,
    )


# -- the metrics, each of per-query outcomes ----------------------------------------------------


def pr_curve_of(found: Outcomes) -> PRCurve:
    """Precision-recall curve from sweeping a threshold over the match scores of known queries.

    Precision = correct accepted / accepted; recall = correct accepted / positive queries.
    Queries with equal scores are accepted together (one point per distinct score). A soft-only
    match is never accepted: neither a true nor a false positive.
    """
    n_positive = int(np.count_nonzero(found.positive & found.known))
    scored = found.matched & found.judged()
    scores = found.score[scored]
    hits = found.correct[scored]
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
    """Area under the PR curve by step integration (average precision): sum of (R_i - R_{i-1}) * P_i, R_0 = 0.

    The terms are added in order of threshold (a running sum), the order :class:`AucPr` adds them
    in for many resamples at once, so both give the same float.
    """
    if len(curve.recall) == 0:
        return 0.0
    recall_steps = np.diff(np.r_[0.0, curve.recall])
    return float(np.cumsum(recall_steps * curve.precision)[-1])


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


def recall_at_n_of(found: Outcomes, *, n: int) -> float:
    """Known positive queries with a true match among their n best-ranked candidates / known positive
    queries; NaN where the ranking holds fewer than n candidates (an adapter with one match per query)."""
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    if n > found.depth:
        return float("nan")
    counted = found.positive & found.known
    total = int(np.count_nonzero(counted))
    hit = counted & (found.first_true_rank >= 1) & (found.first_true_rank <= n)
    return float(np.count_nonzero(hit) / total) if total else 0.0


def match_accuracy_of(found: Outcomes) -> float:
    """Correct matches / matched known queries (the OpenSeqSLAM yardstick); soft-only matches are left out."""
    matched = int(np.count_nonzero(found.matched & found.judged()))
    return float(np.count_nonzero(found.correct & found.known) / matched) if matched else 0.0


def within_d_of(found: Outcomes) -> float:
    """Top-1-within-D: known queries whose match lies within D positions of *the* correct match /
    known queries that have one; NaN where no query has one (ground truth without a reference)."""
    counted = found.has_reference & found.known
    total = int(np.count_nonzero(counted))
    return float(np.count_nonzero(found.within_d & counted) / total) if total else float("nan")


@dataclass(frozen=True)
class RecallAtN:
    """:func:`recall_at_n_of` as a metric of outcomes that the bootstrap also computes for many
    resamples at once (:meth:`of_resamples`): it only counts queries."""

    n: int

    def __call__(self, found: Outcomes) -> float:
        return recall_at_n_of(found, n=self.n)

    def of_resamples(self, found: Outcomes, rows: np.ndarray) -> np.ndarray:
        """The metric of each resample ``found.take(rows[b])``; rows int (B, m). float64 (B,)."""
        if self.n < 1:
            raise ValueError(f"n must be at least 1, got {self.n}")
        if self.n > found.depth:
            return np.full(len(rows), np.nan)
        counted = found.positive & found.known
        hit = counted & (found.first_true_rank >= 1) & (found.first_true_rank <= self.n)
        return _shares(hit, counted, rows, empty=0.0)


@dataclass(frozen=True)
class WithinD:
    """:func:`within_d_of` as a metric of outcomes that the bootstrap also computes for many
    resamples at once (:meth:`of_resamples`)."""

    def __call__(self, found: Outcomes) -> float:
        return within_d_of(found)

    def of_resamples(self, found: Outcomes, rows: np.ndarray) -> np.ndarray:
        """The metric of each resample ``found.take(rows[b])``; rows int (B, m). float64 (B,)."""
        counted = found.has_reference & found.known
        return _shares(found.within_d & counted, counted, rows, empty=float("nan"))


@dataclass(frozen=True)
class AucPr:
    """:func:`auc_pr` of :func:`pr_curve_of` as a metric of outcomes that the bootstrap also computes
    for many resamples at once (:meth:`of_resamples`)."""

    #: Resampled queries held in memory at once (resamples x queries).
    chunk_elements: int = 2_000_000

    def __call__(self, found: Outcomes) -> float:
        return auc_pr(pr_curve_of(found))

    def of_resamples(self, found: Outcomes, rows: np.ndarray) -> np.ndarray:
        """The metric of each resample ``found.take(rows[b])``; rows int (B, m). float64 (B,).

        A resample's curve only depends on which queries it holds, not their order, so each resample
        is taken in score order (stable; unmatched queries, whose score is NaN, last); a threshold
        then accepts a prefix of it, and the curve's points are the ends of its runs of equal score.
        """
        order = np.argsort(found.score, kind="stable")
        rank = np.empty(len(order), np.int64)
        rank[order] = np.arange(len(order))
        scored = (found.matched & found.judged())[order]
        hit = scored & found.correct[order]
        counted = (found.positive & found.known)[order]
        score = found.score[order]
        values = np.empty(len(rows))
        step = max(1, self.chunk_elements // max(1, rows.shape[1]))
        for start in range(0, len(rows), step):
            drawn = np.sort(rank[rows[start:start + step]], axis=1)
            values[start:start + step] = _auc_of_score_ordered(
                scored[drawn], hit[drawn], score[drawn], np.count_nonzero(counted[drawn], axis=1))
        return values


def _auc_of_score_ordered(scored: np.ndarray, hit: np.ndarray, score: np.ndarray, n_positive: np.ndarray) -> np.ndarray:
    """AUC-PR of each row of queries in score order: bool/bool/float64 (B, m), n_positive int (B,).

    At the end of each run of equal scores, TP_j and accepted_j count the row's prefix; the curve's
    term there is (TP_j / P - TP_prev / P) * TP_j / accepted_j (TP_prev: at the run end before),
    zero where TP does not grow (that point adds no recall, or it is no point of the curve: a run
    without accepted queries). The terms are summed in order.
    """
    if score.shape[1] == 0:
        return np.zeros(len(score))
    true_pos = np.cumsum(hit, axis=1, dtype=np.float64)
    accepted = np.cumsum(scored, axis=1, dtype=np.float64)
    run_end = np.ones(score.shape, bool)
    run_end[:, :-1] = score[:, 1:] != score[:, :-1]
    at_ends = np.where(run_end, true_pos, 0.0)
    before = np.zeros_like(at_ends)
    before[:, 1:] = np.maximum.accumulate(at_ends, axis=1)[:, :-1]
    grows = run_end & (true_pos > before)
    positives = np.maximum(n_positive, 1).astype(np.float64)[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        terms = np.where(grows, (true_pos / positives - before / positives) * (true_pos / accepted), 0.0)
    auc = np.cumsum(terms, axis=1)[:, -1]
    return np.where(n_positive > 0, auc, 0.0)


#: The metrics that the bootstrap computes for every resample at once (:meth:`of_resamples`).
BatchMetric = RecallAtN | WithinD | AucPr


def _shares(hit: np.ndarray, counted: np.ndarray, rows: np.ndarray, *, empty: float) -> np.ndarray:
    """Per resample (rows of ``rows``): drawn queries that ``hit`` / drawn queries ``counted``, or
    ``empty`` where none is counted. Counts are integers, so each share is the same correctly
    rounded quotient as the metric's own."""
    totals = np.count_nonzero(counted[rows], axis=1)
    hits = np.count_nonzero(hit[rows], axis=1)
    shares = np.full(len(rows), empty)
    some = totals > 0
    shares[some] = hits[some] / totals[some]
    return shares


# -- the same metrics of matches and ground truth -----------------------------------------------


def correct_matches(matches: Matches, gt: GroundTruth) -> np.ndarray:
    """Boolean array (m,): True where the query's match is one of its true matches."""
    queries = np.arange(len(matches), dtype=np.int64)
    return np.asarray(gt.is_correct(queries, matches.matched_db_index), dtype=bool)


def pr_curve(matches: Matches, gt: GroundTruth) -> PRCurve:
    """:func:`pr_curve_of` the outcomes of ``matches``."""
    return pr_curve_of(outcomes(matches, gt))


def recall_at_1(matches: Matches, gt: GroundTruth) -> float:
    """Correct matches / positive known queries, every match accepted."""
    return recall_at_n_of(outcomes(matches, gt), n=1)


def match_accuracy(matches: Matches, gt: GroundTruth) -> float:
    """Correct matches / matched known queries."""
    return match_accuracy_of(outcomes(matches, gt))


def top_n_candidates(distances: np.ndarray, *, n: int) -> np.ndarray:
    """The n most similar database rows per query column, most similar first (ties: lower row first).

    Parameters
    ----------
    distances : ndarray, shape (n_db, m); lower is more similar.

    Returns
    -------
    ndarray of int64, shape (m, min(n, n_db)).
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    order = np.argsort(distances, axis=0, kind="stable")[:n]
    return order.T.astype(np.int64)


def recall_at_n(distances: np.ndarray, gt: GroundTruth, *, n: int) -> float:
    """Recall@n of a distance matrix (shape (n_db, m)): :func:`recall_at_n_of` with its ranking."""
    ranking = top_n_candidates(distances, n=n)
    found = Matches(ranking[:, 0].copy(), np.take_along_axis(distances, ranking[:, :1].T, axis=0)[0].astype(np.float64),
                    ranking=ranking)
    return recall_at_n_of(outcomes(found, gt), n=n)


def top_n_within_d(candidates: np.ndarray, true_db: np.ndarray, *, d: int) -> float:
    """Lowry and Andreasson's rule: a query is correct when one of its top-N candidates lies within
    ``d`` positions of its true database match. Returns the fraction of queries with a true match
    (``true_db >= 0``) that are correct.

    Parameters
    ----------
    candidates : ndarray of int64, shape (m, N); -1 entries never count.
    true_db : ndarray of int64, shape (m,); *the* correct match, -1 where a query has none (not counted).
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


def top1_within_d(matches: Matches, gt: GroundTruth, *, d: int = WITHIN_D) -> float:
    """Top-N-within-D with N = 1 for an adapter's own matches, counted from *the* correct match
    (``gt.reference_db``): :func:`within_d_of` the outcomes."""
    return within_d_of(outcomes(matches, gt, d=d))


def summarise(matches: Matches, gt: GroundTruth, *, soft: GroundTruth | None = None) -> dict[str, float]:
    """Every scalar metric of one run, by name (``soft``: see :func:`outcomes`)."""
    return summarise_outcomes(outcomes(matches, gt, soft=soft))


def summarise_outcomes(found: Outcomes) -> dict[str, float]:
    """Every scalar metric of one run's outcomes, by name (recall@N is NaN beyond the ranking's depth)."""
    curve = pr_curve_of(found)
    known = found.known
    return {
        "auc_pr": auc_pr(curve),
        "recall_at_100_precision": recall_at_full_precision(curve),
        "f1_max": f1_max(curve),
        "extended_precision": extended_precision(curve),
        **{f"recall_at_{n}": recall_at_n_of(found, n=n) for n in RECALL_NS},
        "match_accuracy": match_accuracy_of(found),
        f"top1_within_{WITHIN_D}": within_d_of(found),
        "n_queries": float(np.count_nonzero(known)),
        "n_unknown": float(np.count_nonzero(~known)),
        "n_positive": float(curve.n_positive),
        "n_matched": float(np.count_nonzero(found.matched & known)),
    }
