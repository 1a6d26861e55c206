"""The aarch64 build (NEON SAD, portable float kernels) gives the same bits as this machine's paths.

Cross-compiles tests/seqslam_arm_harness.c with the kernels' headers and runs it under qemu;
skipped where the cross compiler or qemu is not installed (Debian: gcc-aarch64-linux-gnu,
libc6-dev-arm64-cross, qemu-user), except under CI (``CI=true``), where ``.ci/run`` installs them
and their absence fails the run.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from ci_helpers import skip_unless_ci

from placebench.adapters.seqslam import difference_matrix, enhance_contrast, patch_normalise, sad_matrix, velocity_offsets
from placebench.adapters.seqslam import kernels

REPO = Path(__file__).resolve().parents[1]
FLAGS = ["-O3", "-ffp-contract=off", "-fno-math-errno", "-fno-strict-aliasing", "-Wno-psabi"]


@pytest.fixture(scope="module")
def harness(tmp_path_factory) -> Path:
    compiler, emulator = shutil.which("aarch64-linux-gnu-gcc"), shutil.which("qemu-aarch64")
    if not compiler or not emulator:
        skip_unless_ci("aarch64-linux-gnu-gcc or qemu-aarch64 is not installed")
    binary = tmp_path_factory.mktemp("arm") / "harness"
    subprocess.run(
        [compiler, *FLAGS, "-static", f"-I{REPO / 'placebench' / 'adapters' / 'seqslam'}", str(REPO / "tests" / "seqslam_arm_harness.c"), "-o", str(binary), "-lm"],
        check=True,
        capture_output=True,
    )
    return binary


@pytest.mark.parametrize("n, m, height, width, seed", [(37, 45, 32, 64, 1), (53, 29, 20, 30, 2), (130, 140, 31, 47, 3)])
def test_aarch64_kernels_give_identical_results(harness, tmp_path, n, m, height, width, seed):
    rng = np.random.default_rng(seed)
    db = rng.integers(0, 256, (n, height, width), dtype=np.uint8)
    query = rng.integers(0, 256, (m, height, width), dtype=np.uint8)
    db[:, :8, :8] = 50
    db.tofile(tmp_path / "a.bin")
    query.tofile(tmp_path / "b.bin")
    subprocess.run(["qemu-aarch64", str(harness), str(n), str(m), str(height), str(width)], cwd=tmp_path, check=True)

    def result(name, dtype, shape=None):
        values = np.fromfile(tmp_path / f"{name}.out", dtype)
        return values.reshape(shape) if shape else values

    pdb, pq = patch_normalise(db), patch_normalise(query)
    np.testing.assert_array_equal(result("pa", np.uint8, db.shape), pdb)
    d = difference_matrix(pdb, pq, divisor=n)
    np.testing.assert_array_equal(result("d_neon", np.float32, (n, m)), d)
    np.testing.assert_array_equal(result("d_scalar", np.float32, (n, m)), d)
    np.testing.assert_array_equal(result("sad_raw_neon", np.float32, (n, m)), sad_matrix(db, query))
    dd = enhance_contrast(d)
    assert np.array_equal(result("dd", np.float32, (n, m)), dd, equal_nan=True)

    count = m - 10
    start, best = np.empty(count, np.int64), np.empty(count, np.float32)
    second, velocity = np.empty(count, np.float32), np.empty(count, np.int32)
    offsets = velocity_offsets(ds=10, vmin=0.8, vmax=1.2)
    kernels.native().search(kernels.path_number(), dd, 5, m - 5, offsets, 5, start, best, second, velocity)
    np.testing.assert_array_equal(result("start", np.int64), start)
    assert np.array_equal(result("best", np.float32), best, equal_nan=True)
    assert np.array_equal(result("second", np.float32), second, equal_nan=True)
    np.testing.assert_array_equal(result("vel", np.int32), velocity)
