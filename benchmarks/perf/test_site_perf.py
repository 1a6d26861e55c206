"""Building the leaderboard site from existing results: every bundle of a run of the real config.

    snakemake -j2 all --configfile config/real.yaml     # once, writes results/bundles/*
    pytest benchmarks/perf/test_site_perf.py --benchmark-json=.benchmarks/site.json

Target on the project's 2-core machine: at most 10 s for the five benchmarks of the real config.
Skips when the run's bundles are not there.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from placebench.protocols.benchmark import load_benchmark
from placebench.reporting.site import build_site

REPO = Path(__file__).resolve().parents[2]
TARGET_SITE_S = 10.0


@pytest.fixture(scope="module")
def real_bundles() -> list[Path]:
    config = yaml.safe_load((REPO / "config" / "real.yaml").read_text())
    names = [load_benchmark(REPO / definition).name for definition in config["benchmarks"]]
    bundles = [REPO / "results" / "bundles" / name for name in names]
    missing = [str(b) for b in bundles if not (b / "bundle.json").is_file()]
    if missing:
        pytest.skip(f"no bundles of a run of config/real.yaml: {', '.join(missing)}")
    return bundles


def test_site_of_the_real_config(benchmark, describe, real_bundles, tmp_path):
    out = tmp_path / "site"
    benchmark.pedantic(build_site, args=(real_bundles, out), rounds=3, iterations=1)
    describe(bundles=len(real_bundles))
    pages = sorted(p.parent.name for p in out.glob("*/index.html"))
    assert pages == sorted(b.name for b in real_bundles)
    assert benchmark.stats.stats.max <= TARGET_SITE_S
