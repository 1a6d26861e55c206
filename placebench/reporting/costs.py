"""What each adapter costs, as its own runs measured it.

Snakemake writes a benchmark file for every adapter job and every tile job of the workflow
(``benchmark:`` in ``workflow/rules/adapters.smk`` and ``tiles.smk``): wall-clock seconds, peak
resident memory and CPU seconds of the job. The cost record of a benchmark sums, per adapter, the
jobs of the ranked protocol's pairs:

- ``encode_seconds_per_frame``: wall seconds of the describe jobs of the cases' traversals (one
  per traversal and frame rate, placebench.adapters.features), divided by the frames they described (over
  every column window each job wrote, as their provenance counts them); shared by every adapter
  with the same describe stage (``hog`` and ``seq(hog)``);
- ``seconds_per_query``: wall seconds of the adapter's match jobs and their tiles (compare and
  search), divided by the queries they answered (query frames x views, since every job runs
  every view);
- ``peak_memory_mb``: the largest peak resident memory of any one of those jobs' processes, as
  Snakemake samples it (at the start, then every half second, later every 30 s; a match job's
  process is its ``placebench adapter`` command, with its interpreter and libraries);
- ``descriptor_bytes``: bytes per frame of the features the describe jobs wrote (the first case's
  query traversal, full window: the dtype's size x the values of one row), what the compare
  stage reads per frame;
- ``fit_seconds`` and ``fit_peak_memory_mb``: wall seconds and peak resident memory of the fit
  job of the adapter's describer (``benchmark:`` of the fit rule, ``tiles.smk``), once per
  benchmark on its training data; shared, like the encode time, by every adapter with the same
  describe stage (``pca`` and ``seq(pca)``); None for an adapter that does not fit.

An adapter that only implements ``match()`` has no describe stage, so neither encode time nor
descriptor bytes. Every job's time includes starting its process and reading its inputs.
A figure no run measured is None ("not measured"), never estimated. Costs depend on the machine
and its load, so the record names the machine and lives apart from the result tables, which stay
byte-identical between runs.
"""

from __future__ import annotations

import csv
import json
import os
import platform
from pathlib import Path

import numpy as np

from placebench.atomic import write_json
from placebench.errors import InputError

#: Cost measures: key in a record -> label on the site.
MEASURES = {
    "encode_seconds_per_frame": "encode time per frame (s)",
    "seconds_per_query": "time per query (s)",
    "peak_memory_mb": "peak memory (MB)",
    "descriptor_bytes": "descriptor bytes",
    "fit_seconds": "fit time (s)",
    "fit_peak_memory_mb": "fit peak memory (MB)",
}
_FIELDS = {"s": "wall_s", "max_rss": "max_rss_mb"}


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo`` on Linux), else what the platform reports."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def this_machine() -> dict:
    """CPU model, logical cores, platform: the machine the costs are recorded on (no host name)."""
    return {"cpu": cpu_model(), "cores": os.cpu_count() or 0, "platform": platform.platform()}


def read_job_benchmark(path: str | Path) -> dict[str, float | None]:
    """One Snakemake benchmark file: ``wall_s`` and ``max_rss_mb`` of its job (None where
    the file says ``NA``; with several repeats, the first).

    Raises
    ------
    InputError
        naming the file when it has no header and row, lacks a column or holds a non-number.
    """
    path = Path(path)
    try:
        rows = list(csv.DictReader(path.read_text().splitlines(), delimiter="\t"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, f"cannot be read as a benchmark file: {exc}") from None
    if not rows:
        raise InputError(path, "is not a Snakemake benchmark file: no header and row")
    record = {}
    for column, key in _FIELDS.items():
        if column not in rows[0]:
            raise InputError(path, f"is not a Snakemake benchmark file: no column {column!r}")
        text = (rows[0][column] or "").strip()
        if text in ("", "NA", "-"):
            record[key] = None
            continue
        try:
            record[key] = float(text)
        except ValueError:
            raise InputError(path, f"column {column!r} holds {text!r}, not a number") from None
        if not np.isfinite(record[key]) or record[key] < 0:
            raise InputError(path, f"column {column!r} holds {text!r}, not a non-negative number")
    return record


def descriptor_bytes(features: str | Path) -> int | None:
    """Bytes per frame of a features file the describe stage wrote (``.npy``, shape (N, ...));
    None when it holds no rows (the window was too small for the adapter)."""
    path = Path(features)
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(path, f"cannot be read as a features file: {exc}") from None
    if array.ndim < 1 or array.shape[0] == 0:
        return None
    return int(array.dtype.itemsize * int(np.prod(array.shape[1:], dtype=np.int64)))


def described_frames(folder: str | Path) -> int:
    """Frames a describe job described, over every window it wrote (from their provenance)."""
    total = 0
    for record in sorted(Path(folder).glob("*.json")):
        try:
            total += int(json.loads(record.read_text())["n_frames"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(record, f"is not the provenance of a features file ({exc})") from None
    return total


def encode_cost(jobs: list[str | Path], *, frames: int) -> float | None:
    """Wall seconds per described frame of the describe ``jobs`` (benchmark files), which
    described ``frames`` frames in all; None where a job lacks the figure or nothing was described."""
    wall = _total([read_job_benchmark(path)["wall_s"] for path in jobs])
    return None if wall is None or not frames else wall / frames


def _total(values: list[float | None]) -> float | None:
    return None if not values or any(v is None for v in values) else float(sum(values))


def adapter_cost(jobs: list[str | Path], *, queries: int) -> dict:
    """The time and memory figures of one adapter from the benchmark files of its ``jobs`` (match
    and tile jobs), which answered ``queries`` queries in all; None where any job lacks a figure."""
    records = [read_job_benchmark(path) for path in jobs]
    wall = _total([r["wall_s"] for r in records])
    memory = [r["max_rss_mb"] for r in records]
    return {
        "seconds_per_query": None if wall is None or not queries else wall / queries,
        "peak_memory_mb": None if not memory or any(m is None for m in memory) else float(max(memory)),
        "jobs": len(records),
        "queries": int(queries),
        "wall_s": wall,
    }


def fit_cost(job: str | Path | None) -> dict:
    """``fit_seconds`` and ``fit_peak_memory_mb`` of the fit job whose benchmark file is ``job``;
    both None when there is none (an adapter that does not fit) or the file lacks the figure."""
    record = read_job_benchmark(job) if job is not None else {"wall_s": None, "max_rss_mb": None}
    return {"fit_seconds": record["wall_s"], "fit_peak_memory_mb": record["max_rss_mb"],
            "fit_jobs": 0 if job is None else 1}


def measure_costs(bench, *, runs: dict[str, dict], views: int, out: str | Path) -> None:
    """Write the cost record of ``bench``'s adapters (JSON) to ``out``.

    Parameters
    ----------
    bench : the :class:`placebench.protocols.benchmark.Benchmark`.
    runs : adapter output name -> ``{"jobs": [benchmark files of its match and tile jobs], "queries":
        [query frame tables of the cases the jobs ran on], "describe": None or {"jobs": [benchmark
        files of its describe jobs], "features": [the folders those jobs wrote], "query_features":
        a query traversal's features folder}, "fit": None or the benchmark file of its describer's
        fit job}``; the full window's file of ``query_features`` gives the descriptor size.
    views : views every job computes (its queries are query frames x views).
    """
    from placebench.adapters.features import FULL_WINDOW
    from placebench.adapters.tiles import frame_count

    adapters = {}
    for name, run in sorted(runs.items()):
        record = adapter_cost(run["jobs"], queries=views * sum(frame_count(path) for path in run["queries"]))
        describe = run.get("describe")
        if describe is None:
            record["encode_seconds_per_frame"] = record["descriptor_bytes"] = None
        else:
            described = sum(described_frames(folder) for folder in describe["features"])
            record["encode_seconds_per_frame"] = encode_cost(describe["jobs"], frames=described)
            record["descriptor_bytes"] = descriptor_bytes(Path(describe["query_features"]) / f"{FULL_WINDOW}.npy")
        record.update(fit_cost(run.get("fit")))
        adapters[name] = record
    write_json({"benchmark": bench.name, "protocol": bench.ranked_protocol(), "views": int(views),
                "machine": this_machine(),
                "measured_by": "Snakemake benchmark files of the fit, describe, adapter and tile jobs", "adapters": adapters}, out)
