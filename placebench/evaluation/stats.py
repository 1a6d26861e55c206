"""How sure a figure is: bootstrap confidence intervals over places and paired tests between adapters.

Neighbouring query frames show nearly the same place (and a sequence method's match uses the
queries around it), so queries are not independent draws. The bootstrap therefore resamples
*blocks of consecutive queries* (the circular block bootstrap of Politis and Romano 1992): a
resample of a case of m queries is ``ceil(m / L)`` blocks of L consecutive query positions, each
starting at any of the m positions with equal chance and wrapping from the last query to the
first, put end to end and cut to m (L is at most m / 2: a single block the length of the case
would only rotate it). Wrapping gives every query the same chance to be drawn (a
block that may not wrap draws the first and last queries, such as SeqSLAM's unmatched ones,
less often than the others). A metric of several cases (the
mean over a protocol's pairs) resamples every case on its own and takes the mean of the resampled
metrics. Every adapter on a case sees the same resamples (they are drawn from the case's name and
the seed only), so differences between adapters are paired.

- interval: the 2.5th and 97.5th percentiles of the resampled metric (95%, percentile method).
- paired test of adapters A and B: the resampled differences ``metric(A) - metric(B)`` give the
  standard error ``se`` of the observed difference ``delta``; the two-sided p-value is
  ``2 * Phi(-|delta| / se)`` (1 where both are 0: the adapters agree on every query).
- Holm's step-down correction over every pair of adapters controls the family-wise error rate.

See docs/metrics.md for the defaults and a worked example.
"""

from __future__ import annotations

import functools
import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from placebench.evaluation.metrics import BatchMetric, Outcomes


@dataclass(frozen=True)
class BootstrapSettings:
    """The bootstrap's parameters.

    Attributes
    ----------
    block_length : queries per block (L), at most half a case's queries; 20 covers twice SeqSLAM's
        default sequence of ds = 10.
    resamples : number of resamples (B).
    seed : seed of the random generator (with each case's name).
    level : coverage of the intervals.
    alpha : significance level of the paired tests, after Holm's correction.
    """

    block_length: int = 20
    resamples: int = 1000
    seed: int = 2013
    level: float = 0.95
    alpha: float = 0.05

    def __post_init__(self) -> None:
        if self.block_length < 1 or self.resamples < 1:
            raise ValueError("block_length and resamples must be positive integers")
        if not (0 < self.level < 1 and 0 < self.alpha < 1):
            raise ValueError("level and alpha must lie strictly between 0 and 1")


def block_resamples(n: int, *, block_length: int, resamples: int, rng: np.random.Generator) -> np.ndarray:
    """Circular block bootstrap resamples of ``n`` consecutive positions.

    Returns
    -------
    ndarray of int64, shape (resamples, n): each row one resample (positions in 0..n-1).
    """
    if n == 0:
        return np.zeros((resamples, 0), np.int64)
    # at least two blocks: one block that wraps round a whole case is only a rotation of it
    length = max(1, min(block_length, n // 2))
    blocks = -(-n // length)
    starts = rng.integers(0, n, size=(resamples, blocks))
    rows = (starts[:, :, None] + np.arange(length)[None, None, :]).reshape(resamples, blocks * length) % n
    return rows[:, :n].astype(np.int64)


@functools.lru_cache(maxsize=8)
def case_resamples(case: str, n: int, settings: BootstrapSettings) -> np.ndarray:
    """The resamples of the case named ``case`` (shape (resamples, n), read-only): the same for every
    adapter and view, so they are drawn once and kept (the last few cases)."""
    rng = np.random.default_rng([settings.seed, zlib.crc32(case.encode("utf-8"))])
    rows = block_resamples(n, block_length=settings.block_length, resamples=settings.resamples, rng=rng)
    rows.setflags(write=False)
    return rows


Metric = Callable[[Outcomes], float]


def resampled(runs: Mapping[str, Outcomes], metrics: Mapping[str, Metric], *,
              settings: BootstrapSettings) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Each metric's mean over cases and its resampled values.

    Parameters
    ----------
    runs : case name -> the outcomes of one adapter (one view) on that case.
    metrics : metric name -> function of outcomes; a :data:`~placebench.evaluation.metrics.BatchMetric`
        is computed for every resample at once.

    Returns
    -------
    (estimate by metric name, ndarray of float64 shape (resamples,) by metric name)
    """
    estimate = {name: float(np.mean([fn(found) for found in runs.values()])) for name, fn in metrics.items()}
    totals = {name: np.zeros(settings.resamples) for name in metrics}
    batched = {name: fn for name, fn in metrics.items() if isinstance(fn, BatchMetric)}
    others = {name: fn for name, fn in metrics.items() if name not in batched}
    for case, found in runs.items():
        drawn = case_resamples(case, len(found), settings)
        for name, fn in batched.items():
            totals[name] += fn.of_resamples(found, drawn)
        if not others:
            continue
        by_score, rows = _in_score_order(found, drawn)
        for b in range(settings.resamples):
            sample = by_score.take(rows[b])
            for name, fn in others.items():
                totals[name][b] += fn(sample)
    return estimate, {name: values / len(runs) for name, values in totals.items()}


def _in_score_order(found: Outcomes, rows: np.ndarray) -> tuple[Outcomes, np.ndarray]:
    """``found`` sorted by score (stable, unmatched last) and each resample's positions in it, sorted.

    A resample is a multiset of queries and every metric counts queries, so each resample is taken
    in score order: the precision-recall curve's sort then meets sorted scores, and every metric
    is the same as of the resample in drawn order (tests/test_stats.py checks that it is equal).
    """
    order = np.argsort(found.score, kind="stable")
    # positions as narrow as they fit: numpy sorts 16-bit integers by radix, in linear time
    narrow = np.int16 if len(order) <= np.iinfo(np.int16).max else np.int64
    rank = np.empty(len(order), narrow)
    rank[order] = np.arange(len(order), dtype=narrow)
    return found.take(order), np.sort(rank[rows], axis=1, kind="stable")


def interval(values: np.ndarray, *, level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of resampled values (NaN, NaN where they are NaN)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0 or np.isnan(values).any():
        return float("nan"), float("nan")
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return float(low), float(high)


def paired_p_value(delta: float, differences: np.ndarray) -> float:
    """Two-sided p-value of an observed difference ``delta`` given its resampled values."""
    se = float(np.std(differences, ddof=1)) if len(differences) > 1 else 0.0
    if se == 0.0:
        return 1.0 if delta == 0.0 else 0.0
    # 2 * Phi(-z) = erfc(z / sqrt(2))
    return float(min(1.0, math.erfc(abs(delta) / se / math.sqrt(2))))


def holm(p_values: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values (same order as given).

    The i-th smallest of k p-values is multiplied by k - i + 1 (i from 1), capped at 1, and made
    non-decreasing in that order.
    """
    p = np.asarray(p_values, dtype=np.float64)
    k = len(p)
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, p[order] * (k - np.arange(k)))
    adjusted = np.empty(k)
    adjusted[order] = np.maximum.accumulate(scaled) if k else scaled
    return adjusted


def format_interval(value: float, low: float, high: float, *, digits: int = 3, interval_digits: int = 2) -> str:
    """``0.836 [0.81, 0.86]``: the figure to ``digits`` decimals, its interval to ``interval_digits``,
    rounded outwards so that the printed interval always contains the computed one (``n/a`` for NaN)."""
    if value is None or math.isnan(value):
        return "n/a"
    if math.isnan(low) or math.isnan(high):
        return f"{value:.{digits}f}"
    scale = 10 ** interval_digits
    low, high = math.floor(low * scale + 1e-9) / scale, math.ceil(high * scale - 1e-9) / scale
    return f"{value:.{digits}f} [{low:.{interval_digits}f}, {high:.{interval_digits}f}]"
