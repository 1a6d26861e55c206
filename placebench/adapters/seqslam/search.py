"""OpenSeqSLAM's sequence search over any (enhanced) difference matrix.

For query q (columns ``q - ds/2 .. q + ds/2``) and every database start s (rows, plus one extra
row of +inf so that trajectories running past the database score +inf), the trajectory of
velocity v visits row ``min(s + floor(k v), n)`` in column ``q - ds/2 + k``, k = 0..ds. The
score of s is the smallest (over v) float32 sum along the trajectory, accumulated in k order.
The best start gives the match ``s + ds/2``; the uniqueness ratio is the best score divided by
the best score outside ``|s - best| <= Rwindow/2`` (a float64 quotient, lower is more
distinctive). The first and last ds/2 queries are never matched.

:func:`search_block` searches a block of query columns given those columns plus ds/2 columns of
halo on each side (all rows); blocks put side by side give exactly :func:`sequence_search`.
"""

from __future__ import annotations

import math
import warnings
import dataclasses
from dataclasses import dataclass

import numpy as np

from placebench.adapters import Matches
from placebench.adapters.seqslam import kernels


#: The ratio of a match whose best start has no finite alternative outside the window (best / +inf
#: would be 0, the most confident value): 1, the least confident a ratio can be (no evidence that
#: the best start stands out). The matched position is the original's.
NO_ALTERNATIVE_RATIO = 1.0


@dataclass(frozen=True)
class SequenceParams:
    """Parameters of the contrast enhancement and the sequence search (OpenSeqSLAM's defaults)."""

    R: int = 10
    """Contrast window: each database row is normalised over rows i - R/2 .. i + R/2 (even, >= 0)."""
    ds: int = 10
    """Sequence length: the search uses ds + 1 query frames. An odd ds is rounded up to even, with a warning."""
    vmin: float = 0.8
    """Slowest trajectory velocity (database frames per query frame)."""
    vmax: float = 1.2
    """Fastest trajectory velocity; velocities are (vmin*ds : vmax*ds) / ds in steps of 1/ds."""
    Rwindow: int = 10
    """Window around the best start excluded for the uniqueness ratio (even, >= 0): |s - best| <= Rwindow/2."""
    contrast_enhancement: bool = True
    """Apply the local contrast enhancement before the search (the paper's ablation turns it off)."""
    velocity_corrected_match: bool = False
    """Improvement, off in the original: report the database frame the best trajectory visits at the
    query (s + floor(ds/2 * v)) instead of s + ds/2, which is off by about one frame when v != 1."""

    def check(self) -> None:
        """Raise ``ValueError`` naming the first invalid parameter (:func:`check_sequence_params`)."""
        check_sequence_params(self)

    def sequence(self) -> SequenceParams:
        """The contrast-enhancement and search parameters alone (of a subclass's parameters)."""
        return SequenceParams(**{f.name: getattr(self, f.name) for f in dataclasses.fields(SequenceParams)})


def _check_ds(ds: int) -> int:
    if isinstance(ds, bool) or not isinstance(ds, (int, np.integer)) or ds < 1:
        raise ValueError(f"ds (sequence length) must be a positive integer, got {ds!r}")
    return int(ds)


def check_sequence_params(params: SequenceParams) -> None:
    """Raise ``ValueError`` naming the first invalid parameter (before any expensive work)."""
    ds = _check_ds(params.ds)
    ds += ds % 2
    if isinstance(params.R, bool) or not isinstance(params.R, (int, np.integer)) or params.R < 0 or params.R % 2:
        raise ValueError(f"the contrast window R must be an even integer >= 0, got {params.R!r}")
    if params.R == 0 and params.contrast_enhancement:
        raise ValueError("the contrast window R = 0 normalises every value over itself alone (standard deviation 0): "
                         "every value becomes NaN and nothing matches; use R >= 2, or turn contrast enhancement off")
    uniqueness_half_window(params.Rwindow)
    _check_trajectory_count(ds=ds, vmin=params.vmin, vmax=params.vmax)
    velocity_offsets(ds=ds, vmin=params.vmin, vmax=params.vmax)


#: The most memory the trajectory table (its velocities and row offsets) may take.
MAX_TRAJECTORY_BYTES = 1 << 30


def _check_trajectory_count(*, ds: int, vmin: float, vmax: float) -> None:
    """Refuse, before allocating anything, a velocity range whose trajectory table would not fit."""
    if not (math.isfinite(vmin) and math.isfinite(vmax)) or vmin < 0:
        raise ValueError(f"velocities must be finite and vmin >= 0, got vmin={vmin}, vmax={vmax}")
    count = math.floor(vmax * ds - vmin * ds + 1e-10) + 1
    needed = count * (8 + 4 * (ds + 1))
    if needed > MAX_TRAJECTORY_BYTES:
        raise ValueError(
            f"vmin = {vmin:g} .. vmax = {vmax:g} with ds = {ds} gives {count:,} trajectories per query, whose table "
            f"alone needs {needed / 2**30:,.1f} GiB (at most {MAX_TRAJECTORY_BYTES / 2**30:g} GiB); "
            "narrow the velocity range or shorten ds")


def effective_ds(ds: int) -> int:
    """OpenSeqSLAM's ``ds + mod(ds, 2)``: an odd ds is rounded up to even, with a warning."""
    ds = _check_ds(ds)
    if ds % 2:
        warnings.warn(
            f"ds = {ds} is odd; like the original OpenSeqSLAM, the sequence search uses ds = {ds + 1}",
            UserWarning,
            stacklevel=3,
        )
        return ds + 1
    return ds


def velocity_offsets(*, ds: int, vmin: float, vmax: float) -> np.ndarray:
    """Row offsets ``floor(k * v)`` of every trajectory, for an even ``ds``.

    Velocities are Matlab's ``(vmin*ds : vmax*ds) / ds`` (colon with step 1).

    Returns
    -------
    ndarray of int32, shape (velocities, ds + 1)
    """
    if not (math.isfinite(vmin) and math.isfinite(vmax)) or vmin < 0:
        raise ValueError(f"velocities must be finite and vmin >= 0, got vmin={vmin}, vmax={vmax}")
    low, high = vmin * ds, vmax * ds
    if high < low:
        raise ValueError(f"the velocity range vmin={vmin} .. vmax={vmax} is empty")
    count = math.floor(high - low + 1e-10) + 1
    velocities = (low + np.arange(count)) / ds
    return np.floor(np.arange(ds + 1)[None, :] * velocities[:, None]).astype(np.int32)


def uniqueness_half_window(Rwindow: int) -> int:
    """Rwindow/2 for an even ``Rwindow >= 0``."""
    if isinstance(Rwindow, bool) or not isinstance(Rwindow, (int, np.integer)) or Rwindow < 0 or Rwindow % 2:
        raise ValueError(f"Rwindow must be an even integer >= 0, got {Rwindow!r}")
    return int(Rwindow) // 2


def search_block(
    dd: np.ndarray,
    *,
    queries: tuple[int, int],
    first_column: int,
    n_queries: int,
    ds: int = 10,
    vmin: float = 0.8,
    vmax: float = 1.2,
    Rwindow: int = 10,
    velocity_corrected: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Sequence search for the queries ``queries[0] .. queries[1] - 1`` of a matrix with
    ``n_queries`` columns.

    Parameters
    ----------
    dd : ndarray of float32, shape (n, w): all n database rows of the columns
        ``first_column .. first_column + w - 1`` of the (enhanced) difference matrix; they must
        include ds/2 columns on each side of the matchable queries of the block.
    queries : (a, b), global query indices, b exclusive.
    first_column : global index of ``dd``'s first column.
    n_queries : number of columns of the whole matrix (queries within ds/2 of either end are
        never matched).
    ds : sequence length; must already be even (see :func:`effective_ds`).

    Returns
    -------
    matched : ndarray of int64, shape (b - a,), database index, -1 where unmatched.
    ratio : ndarray of float64, shape (b - a,), uniqueness ratio, NaN where unmatched.
    """
    if dd.dtype != np.float32 or dd.ndim != 2 or (dd.shape[0] > 1 and dd.strides[1] != 4):
        raise ValueError(f"dd must be float32 of shape (n, w) with contiguous rows, got {dd.dtype} {dd.shape}")
    if ds < 2 or ds % 2:
        raise ValueError(f"search_block needs an even ds >= 2, got {ds}")
    a, b = queries
    half = ds // 2
    offsets = velocity_offsets(ds=ds, vmin=vmin, vmax=vmax)
    rwin_half = uniqueness_half_window(Rwindow)
    matched = np.full(max(b - a, 0), -1, np.int64)
    ratio = np.full(max(b - a, 0), np.nan)
    lo, hi = max(a, half), min(b, n_queries - half)
    n = dd.shape[0]
    if hi <= lo or n == 0:
        return matched, ratio
    if Rwindow >= n:
        raise ValueError(
            f"Rwindow = {Rwindow} excludes a window of {Rwindow + 1} frames around the best match from a database of "
            f"{n}: most queries would have no alternative for the uniqueness ratio and silently match nothing; "
            f"use Rwindow < {n}")
    if lo - half < first_column or hi - 1 + half >= first_column + dd.shape[1]:
        raise ValueError(
            f"dd holds columns {first_column}..{first_column + dd.shape[1] - 1}; queries {lo}..{hi - 1} "
            f"need {lo - half}..{hi - 1 + half}"
        )
    count = hi - lo
    start = np.empty(count, np.int64)
    best = np.empty(count, np.float32)
    second = np.empty(count, np.float32)
    velocity = np.empty(count, np.int32)
    path, module = kernels.path_number(), kernels.native()
    local = lo - first_column
    lanes = module.LANES
    tasks = [
        (path, dd, local + q0, local + q1, offsets, rwin_half, start[q0:q1], best[q0:q1], second[q0:q1], velocity[q0:q1])
        for q0, q1 in kernels.split_range(count, max(kernels.thread_count(), -(-count // (64 * lanes))), align=lanes)
    ]
    kernels.run_parallel(module.search, tasks)
    # The original keeps scores in a double array, so the ratio is a double quotient.
    with np.errstate(divide="ignore", invalid="ignore"):
        value = best.astype(np.float64) / second.astype(np.float64)
    ok = ~np.isnan(value)
    value[ok & np.isinf(second)] = NO_ALTERNATIVE_RATIO
    if velocity_corrected:
        position = start + offsets[velocity, half]
    else:
        position = start + half
    position = np.minimum(position, n - 1)
    matched[lo - a : hi - a] = np.where(ok, position, -1)
    ratio[lo - a : hi - a] = np.where(ok, value, np.nan)
    return matched, ratio


def sequence_search(
    dd: np.ndarray,
    *,
    ds: int = 10,
    vmin: float = 0.8,
    vmax: float = 1.2,
    Rwindow: int = 10,
    velocity_corrected: bool = False,
) -> Matches:
    """Sequence search over a whole (enhanced) difference matrix.

    Parameters
    ----------
    dd : ndarray of float32, shape (n, m), rows database, columns query.
    ds : sequence length; an odd value is rounded up to even, with a warning.

    Returns
    -------
    Matches with m entries: matched database index (-1 where unmatched) and uniqueness ratio.
    """
    ds = effective_ds(ds)
    dd = np.ascontiguousarray(dd, dtype=np.float32)
    matched, ratio = search_block(
        dd,
        queries=(0, dd.shape[1]),
        first_column=0,
        n_queries=dd.shape[1],
        ds=ds,
        vmin=vmin,
        vmax=vmax,
        Rwindow=Rwindow,
        velocity_corrected=velocity_corrected,
    )
    return Matches(matched_db_index=matched, score=ratio)
