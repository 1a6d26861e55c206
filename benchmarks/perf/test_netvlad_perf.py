"""NetVLAD performance with 2 torch threads (the adapter's default): describe at least 20 frames/s
at 224x224 RGB (EfficientNet-Lite0 to stride 16, NetVLAD pooling with 64 clusters, PCA-whitening to
128-D); and the fit time on 200 frames (k-means and whitening), recorded. On a loaded machine the
wall rate falls with the load; ``extra_info`` also gives the process's CPU time per round.

    pytest benchmarks/perf/test_netvlad_perf.py --benchmark-json=.benchmarks/netvlad.json
"""

from __future__ import annotations

import os
import platform
import time

import pytest

from placebench.adapters.testing import synthetic_route
from placebench.algorithms.netvlad import NetVLAD

TARGET_FRAMES_PER_S = 20.0
FRAMES = 128


@pytest.fixture(scope="module")
def fitted() -> NetVLAD:
    adapter = NetVLAD(threads=2)
    adapter.fit(synthetic_route(40, height=224, width=224, seed=3, colour=True))
    return adapter


def record(benchmark, **extra):
    benchmark.extra_info.update(threads=2, machine=platform.processor() or platform.machine(),
                                load_average_1min=os.getloadavg()[0], **extra)


def test_netvlad_describe_224(benchmark, fitted):
    images = synthetic_route(FRAMES, height=224, width=224, seed=5, colour=True)
    fitted.describe(images[:32])  # first call: weights into the layout, allocator warm
    cpu = time.process_time()
    benchmark.pedantic(fitted.describe, args=(images,), rounds=3, iterations=1)
    cpu = (time.process_time() - cpu) / 3
    rate = FRAMES / benchmark.stats.stats.median
    # On a shared machine the wall rate depends on the load; the CPU time says what 2 idle cores give.
    record(benchmark, frames=FRAMES, frames_per_s=rate, cpu_s_per_round=cpu, frames_per_s_of_two_idle_cores=FRAMES / (cpu / 2))
    assert rate >= TARGET_FRAMES_PER_S, f"NetVLAD describes {rate:.1f} frames/s at 224x224, target {TARGET_FRAMES_PER_S}"


def test_netvlad_fit_200_frames(benchmark):
    training = synthetic_route(200, height=224, width=224, seed=3, colour=True)

    def fit():
        NetVLAD(threads=2).fit(training)

    benchmark.pedantic(fit, rounds=1, iterations=1)
    record(benchmark, frames=200, fit_s=benchmark.stats.stats.median)
