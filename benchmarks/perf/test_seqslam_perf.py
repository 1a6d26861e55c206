"""SeqSLAM performance: every stage and end to end, at 1,788^2 (the shared Nordland pair) and at
35,768^2 (synthetic frames at full scale). Targets on the project's 2-core machine:

- end to end at 1,788^2: at most 0.8 s;
- SAD: at least 40 G pair-bytes/s (database x query x bytes per image, per second);
- end to end at 35,768^2: at most 120 s with peak memory at most 8 GB.

Each result records the kernel path that ran (``extra_info.kernel_path``).
"""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np
import pytest

from placebench.adapters.seqslam import difference_matrix, enhance_contrast, patch_normalise, sequence_search
from placebench.algorithms.seqslam import SeqSLAM

TARGET_END_TO_END_1788_S = 0.8
TARGET_SAD_PAIR_BYTES_PER_S = 40e9
TARGET_END_TO_END_FULL_S = 120.0
TARGET_PEAK_BYTES = 8e9


def peak_rss_reset() -> bool:
    """Reset the process's peak resident memory (Linux), so the next peak is the next step's."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return True


def peak_rss_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def pair_bytes(db: np.ndarray, query: np.ndarray) -> float:
    return float(len(db)) * len(query) * db[0].size


def normalise_both(db: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return patch_normalise(db), patch_normalise(query)


# ---- 1,788 x 1,788: the shared Nordland pair ---------------------------------------------------


def test_patch_normalisation_1788(benchmark, describe, nordland):
    db, query = nordland
    describe(images=len(db) + len(query))
    benchmark(normalise_both, db, query)


def test_sad_1788(benchmark, describe, nordland):
    db, query = (patch_normalise(x) for x in nordland)
    out = np.empty((len(db), len(query)), np.float32)
    benchmark(difference_matrix, db, query, divisor=len(db), out=out)
    rate = pair_bytes(db, query) / benchmark.stats.stats.min
    describe(n=len(db), m=len(query), pair_bytes_per_s=rate, target=TARGET_SAD_PAIR_BYTES_PER_S)
    assert rate >= TARGET_SAD_PAIR_BYTES_PER_S


def test_enhancement_1788(benchmark, describe, nordland):
    db, query = (patch_normalise(x) for x in nordland)
    d = difference_matrix(db, query, divisor=len(db))
    work = np.empty_like(d)

    def fresh_copy():
        np.copyto(work, d)
        return (work,), {"out": work}

    describe(n=len(db), m=len(query))
    benchmark.pedantic(enhance_contrast, setup=fresh_copy, rounds=20)


def test_search_1788(benchmark, describe, nordland):
    db, query = (patch_normalise(x) for x in nordland)
    dd = enhance_contrast(difference_matrix(db, query, divisor=len(db)))
    describe(n=len(db), m=len(query))
    benchmark(sequence_search, dd)


def test_end_to_end_1788(benchmark, describe, nordland):
    db, query = nordland
    matches = benchmark(SeqSLAM().match, db, query)
    describe(n=len(db), m=len(query), target_s=TARGET_END_TO_END_1788_S, matched=int(np.sum(matches.matched_db_index >= 0)))
    assert benchmark.stats.stats.median <= TARGET_END_TO_END_1788_S


# ---- 35,768 x 35,768: a full season pair, synthetic frames -------------------------------------


class TestFullScaleStages:
    """Each stage once at full scale, sharing one difference matrix (5.1 GB) between the tests."""

    state: dict = {}

    def test_patch_normalisation_full_scale(self, benchmark, describe, full_scale):
        db, query = full_scale
        describe(images=len(db) + len(query))
        self.state["images"] = benchmark.pedantic(normalise_both, args=(db, query), rounds=1)

    def test_sad_full_scale(self, benchmark, describe):
        db, query = self.state["images"]
        out = np.empty((len(db), len(query)), np.float32)
        self.state["d"] = benchmark.pedantic(difference_matrix, args=(db, query), kwargs={"divisor": len(db), "out": out}, rounds=1)
        rate = pair_bytes(db, query) / benchmark.stats.stats.min
        describe(n=len(db), m=len(query), pair_bytes_per_s=rate, target=TARGET_SAD_PAIR_BYTES_PER_S)
        assert rate >= TARGET_SAD_PAIR_BYTES_PER_S

    def test_enhancement_full_scale(self, benchmark, describe):
        d = self.state["d"]
        describe(n=d.shape[0], m=d.shape[1], in_place=True)
        benchmark.pedantic(enhance_contrast, args=(d,), kwargs={"out": d}, rounds=1)

    def test_search_full_scale(self, benchmark, describe):
        d = self.state.pop("d")
        describe(n=d.shape[0], m=d.shape[1])
        benchmark.pedantic(sequence_search, args=(d,), rounds=1)
        del d
        self.state.clear()
        gc.collect()


def test_end_to_end_full_scale(benchmark, describe, full_scale):
    db, query = full_scale
    gc.collect()
    measured = peak_rss_reset()
    matches = benchmark.pedantic(SeqSLAM().match, args=(db, query), rounds=1)
    peak = peak_rss_bytes() if measured else None
    describe(
        n=len(db),
        m=len(query),
        peak_rss_bytes=peak,
        target_s=TARGET_END_TO_END_FULL_S,
        target_peak_bytes=TARGET_PEAK_BYTES,
        matched=int(np.sum(matches.matched_db_index >= 0)),
    )
    assert benchmark.stats.stats.min <= TARGET_END_TO_END_FULL_S
    if peak is not None:
        assert peak <= TARGET_PEAK_BYTES
