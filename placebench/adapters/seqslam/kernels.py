"""The compiled kernels: which instruction-set path runs, and how work is split over threads.

The path is chosen by the environment variable ``PLACEBENCH_KERNEL``: ``auto`` (the default,
the fastest the machine supports), ``scalar`` (portable C), ``avx2``, ``avx512bw`` or ``neon``.
Every path gives bit-identical results. ``PLACEBENCH_THREADS`` sets the number of threads
(default: the CPUs this process may use); the kernels release the GIL, so threads run in parallel.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import cache
from typing import Any

KERNEL_ENV = "PLACEBENCH_KERNEL"
THREADS_ENV = "PLACEBENCH_THREADS"

#: Path names and their numbers in the compiled module, fastest first for ``auto``.
PATHS = {"avx512bw": 2, "avx2": 1, "neon": 3, "scalar": 0}


@cache
def native() -> Any:
    """The compiled module ``placebench.adapters.seqslam._kernels``."""
    try:
        from placebench.adapters.seqslam import _kernels
    except ImportError as exc:
        raise ImportError(
            "placebench's compiled SeqSLAM kernels are not built; run `pip install -e .` in the repository"
        ) from exc
    return _kernels


def available_kernels() -> list[str]:
    """Names of the kernel paths this machine can run, fastest first."""
    module = native()
    return [name for name, number in PATHS.items() if module.supported(number)]


def kernel_path() -> str:
    """The kernel path that runs now, as forced by ``PLACEBENCH_KERNEL`` or chosen automatically."""
    wanted = os.environ.get(KERNEL_ENV, "auto").strip().lower() or "auto"
    available = available_kernels()
    if wanted == "auto":
        return available[0]
    if wanted not in PATHS:
        raise ValueError(f"{KERNEL_ENV}={wanted!r} is not one of auto, {', '.join(PATHS)}")
    if wanted not in available:
        raise ValueError(f"{KERNEL_ENV}={wanted!r} is not supported on this machine (available: {', '.join(available)})")
    return wanted


def path_number() -> int:
    """The compiled module's number for :func:`kernel_path`."""
    return PATHS[kernel_path()]


def thread_count() -> int:
    """Threads to use: ``PLACEBENCH_THREADS`` or the CPUs available to this process."""
    value = os.environ.get(THREADS_ENV, "").strip()
    if value:
        count = int(value)
        if count < 1:
            raise ValueError(f"{THREADS_ENV} must be a positive integer, got {value!r}")
        return count
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def split_range(total: int, parts: int, *, align: int = 1) -> list[tuple[int, int]]:
    """Split ``0..total`` into at most ``parts`` contiguous, non-empty ranges.

    Range boundaries fall on multiples of ``align`` (except the end).
    """
    parts = max(1, min(parts, -(-total // align) if total else 1))
    bounds = [min(total, round(total * p / parts / align) * align) for p in range(parts + 1)]
    bounds[-1] = total
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


@cache
def _executor(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="placebench-kernel")


def run_parallel(function: Callable[..., Any], tasks: Sequence[tuple]) -> list[Any]:
    """Call ``function(*task)`` for every task on the kernel threads; results in task order."""
    workers = thread_count()
    if workers == 1 or len(tasks) <= 1:
        return [function(*task) for task in tasks]
    futures = [_executor(workers).submit(function, *task) for task in tasks]
    return [future.result() for future in futures]
