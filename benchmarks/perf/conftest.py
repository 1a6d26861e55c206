"""Fixtures of the SeqSLAM performance benchmarks (run on demand, not by the test suite).

    pytest benchmarks/perf --benchmark-json=.benchmarks/seqslam.json

``-k "not full_scale"`` skips the 35,768-frame benchmarks (minutes of both cores, 6 GB of memory).
"""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np
import pytest

from placebench.images import read_image_folder
from placebench.seqslam import kernel_path, thread_count

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
#: Frames of a full Nordland season at 1 fps.
FULL_SCALE = 35_768


@pytest.fixture(scope="session")
def nordland() -> tuple[np.ndarray, np.ndarray]:
    """The shared 1,788-frame Nordland pair (summer database, winter query)."""
    root = SHARED / "data" / "nordland-64x32"
    if not root.is_dir():
        pytest.skip(f"real data folder {root} is absent")
    return read_image_folder(root / "summer").images, read_image_folder(root / "winter").images


def synthetic_frames(count: int, seed: int) -> np.ndarray:
    """Deterministic 64x32 frames of a smooth random 'route' with noise, uint8 (count, 32, 64)."""
    rng = np.random.default_rng(seed)
    world = rng.integers(0, 256, (32, 64 + count), dtype=np.uint8)
    frames = np.lib.stride_tricks.sliding_window_view(world, 64, axis=1)[:count].transpose(1, 0, 2)
    noise = rng.integers(0, 16, (count, 32, 64), dtype=np.uint8)
    return np.ascontiguousarray(frames) // 2 + noise


@pytest.fixture(scope="session")
def full_scale() -> tuple[np.ndarray, np.ndarray]:
    """Two synthetic traversals of 35,768 frames each."""
    return synthetic_frames(FULL_SCALE, 1), synthetic_frames(FULL_SCALE, 2)


@pytest.fixture
def describe(benchmark):
    """Record the kernel path, threads and machine with every benchmark."""

    def record(**extra):
        benchmark.extra_info.update(
            kernel_path=kernel_path(),
            threads=thread_count(),
            machine=platform.processor() or platform.machine(),
            **extra,
        )

    return record
