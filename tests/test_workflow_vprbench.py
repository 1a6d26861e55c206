"""Corridor read as a VPR-Bench folder (``ref/``, ``query/``, ``ground_truth_new.npy``) through
the VPR-Bench reader gives the same tables as the Corridor benchmark, whose ground truth the
Corridor converter reads: one real Snakemake run of both definitions."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
import yaml

from workflow_helpers import REPO, snakemake

NAME = "corridor-vpr-bench"


@pytest.fixture(scope="module")
def project(shared_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("vprbench")
    # the VPR-Bench layout, made here from the Corridor files (ReadMe.txt is only a citation)
    layout = root / "data" / "vpr-bench-corridor"
    corridor = shared_dir / "data" / "corridor"
    for folder in ("ref", "query"):
        shutil.copytree(corridor / folder, layout / folder)
    shutil.copy(corridor / "ground_truth_new.npy", layout / "ground_truth_new.npy")
    (root / "config").mkdir()
    (root / "benchmarks").mkdir()
    current = yaml.safe_load((REPO / "benchmarks" / "corridor.yaml").read_text())
    assert current["ground_truth"] == {"kind": "pairs", "file": "ground_truth_new.npy", "format": "corridor-npy"}
    # the two readers of one ground truth compared through the image-difference adapters (the learned
    # ones add nothing to what is compared here)
    current = {**current, "adapters": ["seqslam", "sad", "hog", "seq(sad)", "seq(hog)"]}
    current.pop("training", None)
    vpr_bench = {**current, "name": NAME, "dataset": NAME,
                 "ground_truth": {"kind": "pairs", "file": "ground_truth_new.npy", "format": "vpr-bench"}}
    (root / "benchmarks" / "corridor.yaml").write_text(yaml.safe_dump(current, sort_keys=False))
    (root / "benchmarks" / f"{NAME}.yaml").write_text(yaml.safe_dump(vpr_bench, sort_keys=False))
    config = {"benchmarks": ["benchmarks/corridor.yaml", f"benchmarks/{NAME}.yaml"],
              "data": {"corridor": str(corridor), NAME: str(layout)}, "reports": "reports"}
    (root / "config" / "config.yaml").write_text(yaml.safe_dump(config))
    result = snakemake(root, "all")
    assert result.returncode == 0, result.stderr[-4000:]
    return root


def test_the_ground_truth_is_the_same(project):
    from placebench.truth.groundtruth import read_ground_truth

    case = "ref-query/ref-query"  # protocol ref-query, pair ref (database) - query
    converted = read_ground_truth(project / "results" / "cases" / "corridor" / case / "gt.parquet")
    read = read_ground_truth(project / "results" / "cases" / NAME / case / "gt.parquet")
    assert read.metadata() == converted.metadata()
    assert read.query_pos.tolist() == converted.query_pos.tolist()
    assert read.db_pos.tolist() == converted.db_pos.tolist()
    assert len(read) > 111  # several correct references per query, not just the diagonal


@pytest.mark.parametrize("table", ["metrics.csv", "curves.csv"])
def test_tables_are_identical_but_for_the_benchmark_name(project, table):
    converted = (project / "results" / "tables" / "corridor" / table).read_text()
    read = (project / "results" / "tables" / NAME / table).read_text()
    assert read.count(f"\n{NAME},") == converted.count("\ncorridor,") > 0
    assert read.replace(f"\n{NAME},", "\ncorridor,") == converted


def test_per_query_outcomes_are_identical(project):
    converted = pd.read_parquet(project / "results" / "tables" / "corridor" / "queries.parquet")
    read = pd.read_parquet(project / "results" / "tables" / NAME / "queries.parquet")
    assert set(read["benchmark"]) == {NAME}
    pd.testing.assert_frame_equal(read.assign(benchmark="corridor"), converted)


@pytest.mark.parametrize("table", ["leaderboard.csv", "crop_shift.csv"])
def test_report_tables_are_byte_identical(project, table):
    assert ((project / "reports" / NAME / table).read_bytes()
            == (project / "reports" / "corridor" / table).read_bytes())
