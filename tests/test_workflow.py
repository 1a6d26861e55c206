"""The whole workflow, end to end, on a tiny configuration of the embedded dataset."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
from workflow_helpers import REPO, TINY_BENCHMARK, make_project, snakemake, snakemake_command

@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    root = make_project(tmp_path_factory.mktemp("run1"))
    result = snakemake(root, "all")
    assert result.returncode == 0, result.stderr[-4000:]
    return root


def test_report_ranks_adapters_with_real_numbers(tiny_run):
    board = pd.read_csv(tiny_run / "reports/tiny/leaderboard.csv")
    assert set(board["adapter"]) == {"seqslam", "sad"}
    crops = [c for c in board.columns if c.startswith("R@1 crop")]
    assert len(crops) == 5
    metrics = pd.read_csv(tiny_run / "results/tables/tiny/metrics.csv")
    # the ranking is the order of the mean AUC-PR over the ranked protocol's pairs, full images
    ranked = metrics[(metrics["protocol"] == "seasons") & (metrics["view"] == "full")]
    mean_auc = ranked.groupby("adapter")["auc_pr"].mean().sort_values(ascending=False)
    assert mean_auc.iloc[0] != mean_auc.iloc[1]
    assert list(board.sort_values("rank")["adapter"]) == list(mean_auc.index)
    assert board.set_index("adapter")["AUC-PR"].to_dict() == pytest.approx(mean_auc.to_dict(), abs=1e-5)
    for name in ("AUC-PR", "R@1"):
        assert ((board[f"{name} lo"] <= board[name] + 1e-9) & (board[name] <= board[f"{name} hi"] + 1e-9)).all()
    # recall@N from the single-image ranking; a sequence method ranks nothing beyond its match
    by_adapter = board.set_index("adapter")
    assert by_adapter.loc["sad", "R@1"] <= by_adapter.loc["sad", "R@5"] <= by_adapter.loc["sad", "R@20"]
    assert pd.isna(by_adapter.loc["seqslam", "R@5"])
    assert set(metrics["view"]) == {"full", "crop48-s0", "crop48-s1", "crop48-s2", "crop48-s4", "crop48-s6",
                                    "offset40"}
    seasons = metrics[(metrics["protocol"] == "seasons") & (metrics["view"] == "full")]
    # the route is recognisable: every adapter beats chance (1 / number of database frames) by far
    assert (seasons["recall_at_1"] > 0.2).all(), seasons[["pair", "adapter", "recall_at_1"]]
    alternate = metrics[metrics["protocol"] == "alternate"]
    assert set(alternate["pair"]) == {"summer-o1of3", "summer-o2of3"}
    report = (tiny_run / "reports/tiny/report.md").read_text()
    for heading in ("## Leaderboard", "## Paired comparisons", "## Where methods fail", "## Viewpoint test",
                    "## Precision-recall", "## Loop closure", "## Provenance"):
        assert heading in report
    per_pair = ranked.drop_duplicates("pair")
    unknown, known = int(per_pair["n_unknown"].sum()), int(per_pair["n_queries"].sum())
    assert f"{unknown} of {unknown + known} over the pairs, left out of every metric" in report
    html = (tiny_run / "reports/tiny/report.html").read_text()
    assert "<table" in html and "crop_shift.png" in html


def declared_folders() -> re.Pattern:
    """Every ``directory()`` output of the workflow's rules, as one pattern of the paths under them."""
    texts = [path.read_text() for path in (REPO / "workflow" / "rules").glob("*.smk")]
    folders = [folder.replace("{REPORTS}", "reports").replace("{{", "{").replace("}}", "}")
               for text in texts for folder in re.findall(r'directory\(f?"([^"]+)"\)', text)]
    assert folders
    patterns = [re.sub(r"\\\{\w+\\\}", "[^/]+", re.escape(folder)) for folder in folders]
    return re.compile("|".join(f"(?:{p})/" for p in patterns))


def test_every_file_the_workflow_writes_is_an_output_of_a_rule(tiny_run):
    result = snakemake(tiny_run, "--list-untracked")
    assert result.returncode == 0, result.stderr[-4000:]
    written = [line.strip() for line in (result.stdout + result.stderr).splitlines()
               if line.startswith(("results/", "reports/", "site/", "resources/"))]
    inside = declared_folders()
    undeclared = [path for path in written if not inside.match(path)]
    assert undeclared == []
    # what the report writes by benchmark: a figure per experiment, a table per alternate-frame protocol
    assert (tiny_run / "reports/tiny/protocols/alternate.parquet").is_file()
    assert "reports/tiny/protocols/alternate.parquet" in written


def test_rerun_does_nothing(tiny_run):
    result = snakemake(tiny_run, "all", "--dry-run")
    assert result.returncode == 0
    assert "Nothing to be done" in result.stdout + result.stderr


def test_two_clean_runs_give_identical_tables(tiny_run, tmp_path):
    second = make_project(tmp_path / "run2")
    result = snakemake(second, "all")
    assert result.returncode == 0, result.stderr[-4000:]
    tables = sorted(p.relative_to(tiny_run) for p in (tiny_run / "results/tables").rglob("*") if p.is_file())
    tables += sorted(p.relative_to(tiny_run) for p in (tiny_run / "reports").rglob("*.csv"))
    assert tables
    for path in tables:
        assert (tiny_run / path).read_bytes() == (second / path).read_bytes(), path


def test_interrupted_run_finishes_identically(tiny_run, tmp_path):
    root = make_project(tmp_path / "run3")
    shutil.copytree(tiny_run / "resources", root / "resources")  # the dataset as generated, to save time
    with open(tmp_path / "interrupted.log", "w") as log:
        run = subprocess.Popen(snakemake_command(root, "-j2", "all"), stdout=log, stderr=subprocess.STDOUT,
                               start_new_session=True)
        deadline = time.monotonic() + 600
        while run.poll() is None and time.monotonic() < deadline:
            if len(list((root / "results" / "matches").rglob("*.parquet"))) >= 14:
                break
            time.sleep(0.2)
        os.killpg(run.pid, signal.SIGTERM)
        run.wait(timeout=120)
    assert not (root / "reports/tiny/report.md").exists(), "the run finished before it could be interrupted"
    result = snakemake(root, "all", "--rerun-incomplete")
    assert result.returncode == 0, result.stderr[-4000:]
    for path in (tiny_run / "results/tables/tiny").iterdir():
        assert path.read_bytes() == (root / "results/tables/tiny" / path.name).read_bytes(), path.name


@pytest.mark.parametrize(
    "change, message",
    [
        ({"protocols": {"s": {"kind": "season_pairs", "pairs": [["summer", "autumn"]]}}}, "unknown traversal 'autumn'"),
        ({"adapters": ["sad", "netvlad-nonexistent"]}, "unknown adapter 'netvlad-nonexistent'"),
    ],
)
def test_bad_benchmark_definition_fails_cleanly(tmp_path, change, message):
    root = make_project(tmp_path / "bad", benchmark={**TINY_BENCHMARK, **change})
    result = snakemake(root, "all")
    assert result.returncode != 0
    assert message in result.stderr + result.stdout
    assert "tiny.yaml" in result.stderr + result.stdout
    assert not (root / "results").exists() and not (root / "reports").exists()
