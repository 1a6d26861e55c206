"""Encoding speed of the classical descriptors at 640x360 grey with 2 OpenCV threads (run on demand):

    pytest benchmarks/perf/test_classic_perf.py --benchmark-json=.benchmarks/classic.json

Targets: BoW >= 50 frames/s, VLAD >= 20 frames/s. The frames are Gardens Point day_right resized
to 640x360 when ``../shared`` is present (the model fitted on day_left), else the contract kit's
synthetic route (the model fitted on its training route). Each result records the frames, the
frames per second, the descriptor's size in bytes and the time the fit took.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from placebench.adapters.testing import synthetic_route, training_images
from placebench.algorithms.bow import BoW
from placebench.algorithms.vlad import VLAD

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
THREADS = 2
FRAMES = 50
TARGET_FRAMES_PER_S = {"bow": 50.0, "vlad": 20.0}


@pytest.fixture(scope="module")
def frames() -> dict[str, object]:
    """Training frames and frames to encode, uint8 (N, 360, 640), and where they come from."""
    root = SHARED / "data" / "gardens-point-walking"
    if root.is_dir():
        from placebench.data.images import read_image_folder

        return {"source": "gardens-point-walking day_left (fit), day_right (encoded)",
                "training": read_image_folder(root / "day_left", size=(640, 360)).images,
                "encoded": read_image_folder(root / "day_right", size=(640, 360)).images[:FRAMES]}
    return {"source": "synthetic_route", "training": training_images(height=360, width=640),
            "encoded": synthetic_route(FRAMES, height=360, width=640, seed=5)}


@pytest.mark.parametrize("cls", [BoW, VLAD], ids=["bow", "vlad"])
def test_encoding_speed(benchmark, frames, cls):
    previous = cv2.getNumThreads()
    cv2.setNumThreads(THREADS)
    try:
        adapter = cls()
        start = time.perf_counter()
        adapter.fit(frames["training"])
        fit_s = time.perf_counter() - start
        images = frames["encoded"]
        rows = benchmark.pedantic(adapter.describe, args=(images,), rounds=3, iterations=1, warmup_rounds=1)
    finally:
        cv2.setNumThreads(previous)
    per_s = len(images) / benchmark.stats.stats.mean
    benchmark.extra_info.update(frames=len(images), frames_per_s=per_s, source=frames["source"], fit_s=fit_s,
                                training_frames=len(frames["training"]),
                                descriptor_bytes=int(rows[0].nbytes), threads=THREADS,
                                machine=platform.processor() or platform.machine())
    assert np.isfinite(rows).all()
    assert per_s >= TARGET_FRAMES_PER_S[cls.name], (
        f"{cls.label} encodes {per_s:.1f} frames/s at 640x360, below the target of {TARGET_FRAMES_PER_S[cls.name]}")
