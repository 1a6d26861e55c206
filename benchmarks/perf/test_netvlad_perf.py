"""NetVLAD performance with 1 torch thread (the adapter's default) and with 2: describe at least 20
frames/s at 224x224 RGB (EfficientNet-Lite0 to stride 16, NetVLAD pooling with 64 clusters, PCA-whitening to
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
def model() -> dict:
    adapter = NetVLAD()
    adapter.fit(synthetic_route(40, height=224, width=224, seed=3, colour=True))
    return adapter.fitted_model()


def record(benchmark, *, threads: int, **extra):
    benchmark.extra_info.update(threads=threads, machine=platform.processor() or platform.machine(),
                                load_average_1min=os.getloadavg()[0], **extra)


@pytest.mark.parametrize("threads", [1, 2])
def test_netvlad_describe_224(benchmark, model, threads):
    fitted = NetVLAD(threads=threads)
    fitted.load_model(model)
    images = synthetic_route(FRAMES, height=224, width=224, seed=5, colour=True)
    fitted.describe(images[:32])  # first call: weights into the layout, allocator warm
    cpu = time.process_time()
    benchmark.pedantic(fitted.describe, args=(images,), rounds=3, iterations=1)
    cpu = (time.process_time() - cpu) / 3
    rate = FRAMES / benchmark.stats.stats.median
    # On a shared machine the wall rate depends on the load; the CPU time says what idle cores give.
    record(benchmark, threads=threads, frames=FRAMES, frames_per_s=rate, cpu_s_per_round=cpu,
           frames_per_s_of_idle_cores=FRAMES / (cpu / threads))
    assert rate >= TARGET_FRAMES_PER_S, f"NetVLAD describes {rate:.1f} frames/s at 224x224, target {TARGET_FRAMES_PER_S}"


def test_netvlad_fit_200_frames(benchmark):
    training = synthetic_route(200, height=224, width=224, seed=3, colour=True)

    def fit():
        NetVLAD().fit(training)

    benchmark.pedantic(fit, rounds=1, iterations=1)
    record(benchmark, threads=NetVLAD().params.threads, frames=200, fit_s=benchmark.stats.stats.median)
