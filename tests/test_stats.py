"""Bootstrap intervals over blocks of queries, paired tests and Holm's correction."""

from __future__ import annotations

import math
from functools import partial

import numpy as np
import pandas as pd
import pytest

from placebench.adapters import Matches
from placebench.evaluation import metrics
from placebench.pipeline import outcomes_frame
from placebench.reporting.report import Intervals, leaderboard, paired_comparisons
from placebench.truth.groundtruth import by_frame_sync
from placebench.evaluation.stats import (
    BootstrapSettings,
    block_resamples,
    format_interval,
    holm,
    interval,
    paired_p_value,
    resampled,
)
from placebench.protocols.views import VIEWS


def test_block_resamples_are_runs_of_consecutive_queries():
    rows = block_resamples(50, block_length=10, resamples=200, rng=np.random.default_rng(1))
    assert rows.shape == (200, 50) and rows.min() >= 0 and rows.max() <= 49
    # five blocks of ten: inside a block each position follows the previous one (wrapping 49 -> 0)
    steps = (np.diff(rows.reshape(200, 5, 10), axis=2)) % 50
    assert (steps == 1).all()
    # circular: the first and the last query are drawn as often as a middle one, about 1 in 50
    counts = np.bincount(rows.ravel(), minlength=50) / rows.size
    assert counts[0] == pytest.approx(1 / 50, rel=0.25) and counts[49] == pytest.approx(1 / 50, rel=0.25)
    again = block_resamples(50, block_length=10, resamples=200, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(rows, again)


def test_a_block_never_covers_a_whole_case():
    rows = block_resamples(6, block_length=20, resamples=50, rng=np.random.default_rng(0))
    steps = np.diff(rows.reshape(50, 2, 3), axis=2) % 6
    assert (steps == 1).all()  # blocks of 3: two per resample


def test_holm_hand_computed():
    # sorted 0.01, 0.03, 0.04 -> 3 * 0.01 = 0.03, 2 * 0.03 = 0.06, 1 * 0.04 = 0.04 -> made monotone 0.06
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(holm([0.5, 0.9]), [1.0, 1.0])
    assert len(holm([])) == 0


def test_paired_p_value():
    assert paired_p_value(0.0, np.zeros(100)) == 1.0
    # observed 0.1 with a standard error of 0.05: z = 2, two-sided p = 0.0455
    differences = np.r_[np.full(50, 0.05), np.full(50, 0.15)]
    se = np.std(differences, ddof=1)
    assert paired_p_value(0.1, differences) == pytest.approx(2 * (1 - 0.5 * (1 + math.erf(0.1 / se / math.sqrt(2)))))


def test_interval_and_its_display():
    assert interval(np.arange(101) / 100) == pytest.approx((0.025, 0.975))
    assert format_interval(0.836, 0.8149, 0.8601) == "0.836 [0.81, 0.87]"
    assert format_interval(0.5, 0.5, 0.5) == "0.500 [0.50, 0.50]"
    assert format_interval(float("nan"), 0.1, 0.2) == "n/a"


def run(correct_share: float, *, seed: int, m: int = 300):
    """Outcomes of a made-up adapter on a frame-synchronised case of m queries: each query is
    matched correctly with probability ``correct_share``; correct matches score lower."""
    rng = np.random.default_rng(seed)
    gt = by_frame_sync(np.arange(m), np.arange(m), tolerance_frames=0)
    right = rng.random(m) < correct_share
    matched = np.where(right, np.arange(m), (np.arange(m) + 7) % m)
    score = np.where(right, rng.uniform(0, 0.6, m), rng.uniform(0.4, 1, m))
    return metrics.outcomes(Matches(matched.astype(np.int64), score), gt)


def tables(runs: dict[str, metrics.Outcomes]):
    """Metrics rows (every view, so the adapters are ranked) and per-query rows for one pair."""
    rows, queries = [], []
    for adapter, found in runs.items():
        for view in VIEWS:
            keys = {"protocol": "seasons", "pair": "a-b", "adapter": adapter, "label": adapter.upper(), "view": view}
            rows.append({**keys, **metrics.summarise_outcomes(found)})
            queries.append(outcomes_frame(found, keys=keys))
    return pd.DataFrame(rows), pd.concat(queries, ignore_index=True)


def compare(runs, settings=BootstrapSettings(resamples=300)):
    table, queries = tables(runs)
    intervals = Intervals(queries, settings=settings)
    board, _ = leaderboard(table, protocol="seasons", adapters=list(runs), intervals=intervals)
    return board, paired_comparisons(board, intervals, protocol="seasons", pairs=["a-b"])


@pytest.mark.parametrize("seed", range(5))
def test_identical_adapters_are_never_marked_different(seed):
    same = run(0.6, seed=seed)
    board, comparisons = compare({"one": same, "two": same})
    assert comparisons["p"].tolist() == [1.0]
    assert not comparisons["significant"].any()
    assert board["AUC-PR lo"].iloc[0] <= board["AUC-PR"].iloc[0] <= board["AUC-PR hi"].iloc[0]


def test_clearly_different_adapters_are_marked_different_and_close_ones_are_not():
    good, bad, also_good = run(0.9, seed=1), run(0.3, seed=2), run(0.9, seed=1)
    board, comparisons = compare({"good": good, "bad": bad, "twin": also_good})
    by_pair = {(row.adapter, row.other): row for row in comparisons.itertuples()}
    ranked = list(board["adapter"])
    assert ranked[-1] == "bad"
    assert by_pair[(ranked[0], "bad")].significant and by_pair[(ranked[1], "bad")].significant
    assert not by_pair[(ranked[0], ranked[1])].significant
    # three comparisons: Holm multiplies the smallest p-value by 3
    assert comparisons["p (Holm)"].min() == pytest.approx(min(1.0, 3 * comparisons["p"].min()))


def test_intervals_are_seeded_and_shared_by_adapters():
    found = run(0.6, seed=3)
    settings = BootstrapSettings(resamples=100, seed=11)
    first = resampled({"seasons/a-b": found}, {"r1": partial(metrics.recall_at_n_of, n=1)}, settings=settings)
    second = resampled({"seasons/a-b": found}, {"r1": partial(metrics.recall_at_n_of, n=1)}, settings=settings)
    np.testing.assert_array_equal(first[1]["r1"], second[1]["r1"])
    other = resampled({"seasons/a-b": found}, {"r1": partial(metrics.recall_at_n_of, n=1)},
                      settings=BootstrapSettings(resamples=100, seed=12))
    assert not np.array_equal(first[1]["r1"], other[1]["r1"])


def test_claim_verdicts():
    from placebench.reporting.report import check_claim

    good, bad = run(0.9, seed=1), run(0.3, seed=2)
    table, queries = tables({"good": good, "bad": bad, "twin": good})
    intervals = Intervals(queries, settings=BootstrapSettings(resamples=300))

    def verdict(*expect):
        claim = {"text": "good beats bad", "source": "a paper, §1", "metric": "recall_at_1", "expect": list(expect)}
        return check_claim(claim, table, protocol="seasons", pairs=["a-b"], intervals=intervals, labels={})

    assert "SUPPORTS" in verdict("good > bad")
    assert "CONTRADICTS" in verdict("bad > good")
    assert "CANNOT TELL" in verdict("good > twin")
    # one comparison against the claim decides, whatever the others say
    assert "CONTRADICTS" in verdict("good > bad", "bad > twin")
    assert verdict("good > bad").startswith("Claim (a paper, §1): \u201cgood beats bad\u201d")
    assert "CANNOT TELL" in check_claim({"text": "t", "source": "s", "metric": "recall_at_1", "expect": ["good > bad"]},
                                        table, protocol="seasons", pairs=["a-b"], intervals=None, labels={})


def test_resampled_metrics_equal_those_of_each_resample_in_drawn_order():
    # ties in score, unmatched queries and soft-only matches: every metric of every resample must be
    # exactly that of the resample taken as drawn (the order only speeds the curve's sort up)
    from placebench.evaluation.stats import case_resamples
    from placebench.reporting.report import INTERVAL_METRICS

    rng = np.random.default_rng(5)
    m = 240
    gt = by_frame_sync(np.arange(m), np.arange(m), tolerance_frames=1)
    soft = by_frame_sync(np.arange(m), np.arange(m), tolerance_frames=3)
    matched = np.where(rng.random(m) < 0.5, np.arange(m), rng.integers(0, m, m)).astype(np.int64)
    matched[rng.random(m) < 0.1] = -1
    score = np.round(rng.random(m), 1)  # ten distinct scores: many ties
    score[matched < 0] = np.nan
    ranking = np.stack([matched, (matched + 2) % m, (matched + 1) % m, (matched + 5) % m, (matched + 3) % m], 1)
    ranking[matched < 0] = 0
    ranking[:, 0] = matched
    found = metrics.outcomes(Matches(matched, score, ranking), gt, soft=soft)
    assert found.soft_only.any() and (~found.matched).any()
    settings = BootstrapSettings(resamples=50, seed=3)
    wanted = dict(INTERVAL_METRICS)
    assert np.isnan(wanted["recall_at_10"](found))  # the ranking holds 5
    _, values = resampled({"seasons/a-b": found}, wanted, settings=settings)
    rows = case_resamples("seasons/a-b", m, settings)
    for name, fn in wanted.items():
        drawn = np.array([fn(found.take(rows[b])) for b in range(settings.resamples)])
        np.testing.assert_array_equal(values[name], drawn, err_msg=name)


@pytest.mark.parametrize("kind", ["ties", "no-positive", "all-unmatched", "one-query"])
def test_auc_of_all_resamples_at_once_is_that_of_each_resample_whatever_the_chunks(kind):
    rng = np.random.default_rng(11)
    m = 1 if kind == "one-query" else 90
    gt = by_frame_sync(np.arange(m), np.arange(m), tolerance_frames=1)
    matched = np.where(rng.random(m) < 0.6, np.arange(m), rng.integers(0, m, m)).astype(np.int64)
    if kind == "all-unmatched":
        matched[:] = -1
    score = np.round(rng.random(m), 1)
    score[matched < 0] = np.nan
    found = metrics.outcomes(Matches(matched, score), gt)
    if kind == "no-positive":
        found = metrics.Outcomes(**{**found.__dict__, "positive": np.zeros(m, bool)})
    rows = block_resamples(m, block_length=5, resamples=37, rng=np.random.default_rng(2))
    each = np.array([metrics.auc_pr(metrics.pr_curve_of(found.take(r))) for r in rows])
    for chunk in (1, 7 * m, 10**6):  # one resample at a time, 7 at a time (the last chunk short), all
        np.testing.assert_array_equal(metrics.AucPr(chunk_elements=chunk).of_resamples(found, rows), each)
    if kind in ("no-positive", "all-unmatched"):
        assert not each.any()
    elif kind == "ties":
        assert each.min() < each.max()
