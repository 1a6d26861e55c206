"""Descriptor matching at full scale: a 35,768 x 35,768 case of 128-D float32 descriptors, squared
Euclidean distances and the nearest search (the ranking of depth 20), through the path the match
job of a case takes from its features (:func:`placebench.adapters.tiles.match_case_features`).

Targets on 2 threads: at most 10 s (the best of 3 rounds) and a peak memory of at most 8 GB. On
a machine with more cores, run with 2 threads for BLAS and for placebench::

    OPENBLAS_NUM_THREADS=2 PLACEBENCH_THREADS=2 pytest benchmarks/perf/test_matching_perf.py \\
        --benchmark-json=.benchmarks/matching.json

The peak memory is measured in a process of its own (its peak resident set, ``VmHWM``), with the
wall and CPU time of its one match (CPU time, unlike wall time, changes little when other work
shares the cores).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from placebench.adapters import DescriptorAdapter, Matches
from placebench.adapters.distances import squared_euclidean
from placebench.adapters.features import Features
from placebench.adapters.tiles import match_case_features, plan_tiles

TARGET_S = 10.0
TARGET_PEAK_BYTES = 8e9
FULL_SCALE = 35_768
DIMENSIONS = 128
THREADS = "2"


@dataclass(frozen=True)
class NoParams:
    pass


class UnitDescriptors(DescriptorAdapter):
    """Images as L2-normalised float32 vectors, compared by squared Euclidean distance."""

    name, label, variants, Params = "unit-descriptors", "Unit descriptors", {"unit-descriptors": {}}, NoParams

    def describe(self, images: np.ndarray) -> np.ndarray:
        return normalised(images.reshape(len(images), -1).astype(np.float32))

    def compare(self, db_features: np.ndarray, query_features: np.ndarray, *, n_db: int) -> np.ndarray:
        return squared_euclidean(db_features, query_features)


def normalised(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def descriptors(count: int, *, seed: int = 0, noise: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Random unit database descriptors, float32 (count, 128), and query descriptors: query i is
    database descriptor i with Gaussian noise of ``noise`` per dimension, normalised again."""
    rng = np.random.default_rng(seed)
    db = normalised(rng.standard_normal((count, DIMENSIONS), dtype=np.float32))
    query = normalised(db + noise * rng.standard_normal((count, DIMENSIONS), dtype=np.float32))
    return db, query


def match(db: np.ndarray, query: np.ndarray) -> Matches:
    """The match job's path for a case of one tile, from its features, one view."""
    features = {"full": (Features(db, None, {}), Features(query, None, {}))}
    plan = plan_tiles(len(db), len(query), size=max(len(db), len(query)))
    return match_case_features(UnitDescriptors(), features, plan=plan, views=["full"])["full"]


def check_matches(found: Matches, db: np.ndarray, query: np.ndarray, *, sample: int = 64) -> None:
    """Query i's match is database i (the noise is far below the distance between random unit
    vectors), and the scores and rankings of a sample of queries are those of a whole sort."""
    assert (found.matched_db_index == np.arange(len(query))).mean() >= 0.99
    columns = np.random.default_rng(1).choice(len(query), sample, replace=False)
    distances = squared_euclidean(db, query[columns])
    assert np.array_equal(found.ranking[columns], np.argsort(distances, axis=0, kind="stable")[:20].T)
    assert np.array_equal(found.score[columns], distances[found.ranking[columns, 0], np.arange(sample)])


@pytest.fixture(scope="module")
def full_scale_descriptors() -> tuple[np.ndarray, np.ndarray]:
    return descriptors(FULL_SCALE)


def test_matching_full_scale(benchmark, full_scale_descriptors, monkeypatch):
    monkeypatch.setenv("PLACEBENCH_THREADS", THREADS)
    db, query = full_scale_descriptors
    benchmark.extra_info.update(n_db=len(db), n_query=len(query), dimensions=DIMENSIONS, cpus=os.cpu_count(),
                                blas_threads=os.environ.get("OPENBLAS_NUM_THREADS"), threads=THREADS)
    found = benchmark.pedantic(match, args=(db, query), rounds=3, iterations=1, warmup_rounds=0)
    check_matches(found, db, query)
    assert benchmark.stats.stats.min <= TARGET_S


CHILD = """
import json, resource, sys, time
sys.path.insert(0, {here!r})
from test_matching_perf import FULL_SCALE, descriptors, match
db, query = descriptors(FULL_SCALE)
def cpu():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime
def peak_rss():  # VmHWM: this process's own peak (ru_maxrss also counts the parent's at the fork)
    line = next(line for line in open("/proc/self/status") if line.startswith("VmHWM:"))
    return int(line.split()[1]) * 1024
before, cpu_before = peak_rss(), cpu()
start = time.perf_counter()
found = match(db, query)
seconds = time.perf_counter() - start
peak = peak_rss()
print(json.dumps({{"seconds": seconds, "cpu_s": cpu() - cpu_before, "peak_bytes": peak,
                  "peak_before_match_bytes": before,
                  "correct": float((found.matched_db_index == range(len(query))).mean())}}))
"""


def test_matching_full_scale_peak_memory(benchmark):
    env = {**os.environ, "OPENBLAS_NUM_THREADS": THREADS, "PLACEBENCH_THREADS": THREADS}
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CHILD.format(here=str(Path(__file__).parent))], env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    measured = json.loads(done.stdout.splitlines()[-1])
    benchmark.extra_info.update(measured, process_s=time.perf_counter() - started)
    benchmark.pedantic(lambda: None, rounds=1, iterations=1)  # the numbers are in extra_info
    assert measured["correct"] >= 0.99
    assert measured["peak_bytes"] <= TARGET_PEAK_BYTES
