"""What each adapter costs, as its own runs measured it.

Snakemake writes a benchmark file for every adapter job and every tile job of the workflow
(``benchmark:`` in ``workflow/rules/adapters.smk`` and ``tiles.smk``): wall-clock seconds, peak
resident memory and CPU seconds of the job. The cost record of a benchmark sums, per adapter, the
jobs of the ranked protocol's pairs:

- ``seconds_per_query``: wall seconds of the adapter's match jobs and their tiles, divided by the
  queries they answered (query frames x views, since every job runs every view);
- ``peak_memory_mb``: the largest peak resident memory of any one of those jobs' processes, as
  Snakemake samples it (at the start, then every half second, later every 30 s; a match job's
  process is the Snakemake job process that runs it, with its interpreter and libraries);
- ``descriptor_bytes``: bytes of the descriptor of one query frame, where the adapter (or the
  inner adapter of ``seq(...)``) computes descriptors (``descriptors(images) -> (N, D)``);
  None where it does not, since then nothing it outputs has a size per frame.

A figure no run measured is None ("not measured"), never estimated. Costs depend on the machine
and its load, so the record names the machine and lives apart from the result tables, which stay
byte-identical between runs.
"""

from __future__ import annotations

import csv
import os
import platform
from pathlib import Path

import numpy as np

from placebench.atomic import write_json
from placebench.errors import InputError

#: Cost measures: key in a record -> label on the site.
MEASURES = {
    "seconds_per_query": "time per query (s)",
    "peak_memory_mb": "peak memory (MB)",
    "descriptor_bytes": "descriptor bytes",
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


def descriptor_bytes(adapter, images: np.ndarray) -> int | None:
    """Bytes of the descriptor ``adapter`` computes for one image of ``images`` (uint8 (N, H, W));
    None when the adapter (or the inner adapter of a sequence matcher) computes no descriptors."""
    describer = adapter if hasattr(adapter, "descriptors") else getattr(adapter, "inner", None)
    if describer is None or not hasattr(describer, "descriptors"):
        return None
    descriptors = np.asarray(describer.descriptors(images[:1]))
    return int(descriptors.nbytes // max(len(descriptors), 1))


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


def measure_costs(bench, *, runs: dict[str, dict], views: int, out: str | Path) -> None:
    """Write the cost record of ``bench``'s adapters (JSON) to ``out``.

    Parameters
    ----------
    bench : the :class:`placebench.benchmark.Benchmark`.
    runs : adapter output name -> ``{"spec": ..., "jobs": [benchmark files], "queries": [query frame
        tables of the cases the jobs ran on]}``.
    views : views every job computes (its queries are query frames x views).
    """
    from placebench.frametable import read_frame_table
    from placebench.registry import make_adapter

    adapters = {}
    for name, run in sorted(runs.items()):
        tables = [read_frame_table(path) for path in run["queries"]]
        record = adapter_cost(run["jobs"], queries=views * sum(len(t) for t in tables))
        record["descriptor_bytes"] = descriptor_bytes(make_adapter(run["spec"]), tables[0].images) if tables else None
        adapters[name] = record
    write_json({"benchmark": bench.name, "protocol": bench.ranked_protocol(), "views": int(views),
                "machine": this_machine(),
                "measured_by": "Snakemake benchmark files of the adapter and tile jobs", "adapters": adapters}, out)
