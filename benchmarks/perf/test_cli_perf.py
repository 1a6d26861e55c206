"""The command line as a user runs it, each round a fresh process: ``placebench --help`` and
``placebench match seqslam`` on the shared 1,788-frame Nordland pair (interpreter start, imports,
reading the 3,576 PNGs, matching and writing the CSV). Targets on the project's 2-core machine:

- ``placebench --help``: at most 0.3 s;
- ``placebench match seqslam summer/ winter/ -o matches.csv``: at most 0.6 s.

    pytest benchmarks/perf/test_cli_perf.py --benchmark-json=.benchmarks/cli.json

Each result records the load average around the rounds (``extra_info.load_before``/``load_after``)
and the CPU time of every round (``extra_info.cpu_s``): other work on a shared machine slows a whole
process down more than it slows a kernel.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[2].parent / "shared"

TARGET_HELP_S = 0.3
TARGET_MATCH_1788_S = 0.6
ROUNDS = 7


def placebench_command() -> list[str]:
    """The console script of this environment (``python -m placebench.cli`` when it is not installed)."""
    script = shutil.which("placebench", path=str(Path(sys.executable).parent))
    return [script] if script else [sys.executable, "-m", "placebench.cli"]


def run(command: list[str], cpu_s: list[float]) -> subprocess.CompletedProcess:
    """Run ``command``; append the CPU time it used (user + system, all its threads) to ``cpu_s``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run(command, capture_output=True, text=True, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s.append(round(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, 4))
    return result


def load() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def test_help_process(benchmark, describe):
    before, cpu_s = load(), []
    result = benchmark.pedantic(run, args=(placebench_command() + ["--help"], cpu_s), rounds=ROUNDS, warmup_rounds=1)
    describe(target_s=TARGET_HELP_S, load_before=before, load_after=load(), cpu_s=cpu_s)
    assert "match" in result.stdout and "describe" in result.stdout
    assert benchmark.stats.stats.median <= TARGET_HELP_S


def test_match_seqslam_1788_process(benchmark, describe, tmp_path):
    data, golden = SHARED / "data" / "nordland-64x32", SHARED / "golden" / "openseqslam" / "nordland-1788" / "matches.csv"
    if not data.is_dir():
        pytest.skip(f"real data folder {data} is absent")
    out = tmp_path / "matches.csv"
    command = placebench_command() + ["match", "seqslam", str(data / "summer"), str(data / "winter"), "-o", str(out)]
    before, cpu_s = load(), []
    benchmark.pedantic(run, args=(command, cpu_s), rounds=ROUNDS, warmup_rounds=1)
    describe(n=1788, m=1788, target_s=TARGET_MATCH_1788_S, load_before=before, load_after=load(), cpu_s=cpu_s)
    rows = out.read_text().splitlines()
    assert rows[0] == "query_index,matched_db_index,score" and len(rows) == 1789
    if golden.is_file():  # the original's matched frame for every query
        assert [row.split(",")[1] for row in rows[1:]] == [row.split(",")[1] for row in golden.read_text().splitlines()[1:]]
    assert benchmark.stats.stats.median <= TARGET_MATCH_1788_S
