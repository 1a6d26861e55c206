"""Fixtures of the SeqSLAM performance benchmarks (run on demand, not by the test suite).

    pytest benchmarks/perf --benchmark-json=.benchmarks/seqslam.json

``-k "not full_scale"`` skips the 35,768-frame benchmarks (minutes of both cores, 6 GB of memory).
"""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np
import pytest

from placebench.adapters.seqslam import kernel_path, thread_count
from placebench.data.images import read_image_folder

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


def synthetic_frames(count: int, *, noise_seed: int, world_seed: int = 0) -> np.ndarray:
    """Deterministic 64x32 frames along a random 'route' (one pixel column per frame) with noise,
    uint8 (count, 32, 64). Two traversals of one world differ only by their noise."""
    world = np.random.default_rng(world_seed).integers(0, 256, (32, 64 + count), dtype=np.uint8)
    frames = np.lib.stride_tricks.sliding_window_view(world, 64, axis=1)[:, :count].transpose(1, 0, 2)
    noise = np.random.default_rng(noise_seed).integers(0, 32, (count, 32, 64), dtype=np.uint8)
    return np.ascontiguousarray(frames) // 2 + noise


@pytest.fixture(scope="session")
def full_scale() -> tuple[np.ndarray, np.ndarray]:
    """Two synthetic traversals of one route, 35,768 frames each."""
    return synthetic_frames(FULL_SCALE, noise_seed=1), synthetic_frames(FULL_SCALE, noise_seed=2)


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
