"""``placebench evaluate``: one pair of folders, the workflow's own rules, the workflow's numbers."""

import subprocess
import sys

import pandas as pd
import pytest
import yaml

from workflow_helpers import REPO, snakemake

ADAPTERS = ["sad", "hog", "seq(hog)"]
PLACEBENCH = [sys.executable, "-m", "placebench.cli"]
NUMBERS = ["auc_pr", "recall_at_100_precision", "f1_max", "extended_precision", "recall_at_1", "recall_at_5",
           "recall_at_10", "recall_at_20", "match_accuracy", "top1_within_2", "n_queries", "n_positive", "n_matched"]


@pytest.fixture(scope="module")
def gardens(request):
    return request.getfixturevalue("shared_dir") / "data" / "gardens-point-walking"


def placebench(*args, cwd):
    return subprocess.run([*PLACEBENCH, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def by_adapter_and_view(frame):
    return frame.set_index(["adapter", "view"]).sort_index()[NUMBERS]


def test_evaluate_equals_the_workflow_on_gardens_point(gardens, tmp_path):
    bench = yaml.safe_load((REPO / "benchmarks/gardens-point.yaml").read_text())
    bench["adapters"] = ADAPTERS
    bench.pop("examples")  # pictures of adapters this test does not run
    bench["protocols"] = {"day-night": bench["protocols"]["day-night"]}
    project = tmp_path / "project"
    (project / "benchmarks").mkdir(parents=True)
    (project / "config").mkdir()
    (project / "benchmarks/gardens-point.yaml").write_text(yaml.safe_dump(bench, sort_keys=False))
    (project / "config/config.yaml").write_text(yaml.safe_dump(
        {"benchmarks": ["benchmarks/gardens-point.yaml"], "data": {"gardens-point": str(gardens)},
         "reports": "reports"}))
    result = snakemake(project, "results/tables/gardens-point/metrics.csv")  # the workflow's numbers, no report
    assert result.returncode == 0, result.stderr[-3000:]
    workflow = pd.read_csv(project / "results/tables/gardens-point/metrics.csv")

    found = placebench("evaluate", gardens / "day_right", gardens / "night_right", "--frame-sync", 2,
                       "--adapters", ",".join(ADAPTERS), "-j2", "-o", tmp_path / "report", cwd=tmp_path)
    assert found.returncode == 0, found.stderr[-3000:]
    quick = pd.read_csv(tmp_path / "report/tables/metrics.csv")
    assert len(quick) == len(ADAPTERS) * 7  # every adapter on every view of the viewpoint test
    pd.testing.assert_frame_equal(by_adapter_and_view(quick), by_adapter_and_view(workflow))
    report = (tmp_path / "report/report.md").read_text()
    assert "## Leaderboard" in report

    # the same pairs from VPR-Bench's file, its indices 200 and 201 clipped: the same numbers but
    # top-1-within-D, which explicit pairs leave undefined
    clipped = placebench("evaluate", gardens / "day_right", gardens / "night_right", "--ground-truth",
                         gardens / "ground-truth/vpr-bench_ground_truth_new.npy", "--out-of-range", "clip",
                         "--adapters", ",".join(ADAPTERS), "-j2", "-o", tmp_path / "vprbench", cwd=tmp_path)
    assert clipped.returncode == 0, clipped.stderr[-3000:]
    assert "rows 198, 199 name 3 reference indices outside 0..199" in clipped.stderr
    from_file = by_adapter_and_view(pd.read_csv(tmp_path / "vprbench/tables/metrics.csv"))
    assert from_file["top1_within_2"].isna().all()
    others = [c for c in NUMBERS if c != "top1_within_2"]
    pd.testing.assert_frame_equal(from_file[others], by_adapter_and_view(workflow)[others])


def test_evaluate_refuses_a_defective_ground_truth_file_before_running(gardens, tmp_path):
    source = gardens / "ground-truth/vpr-bench_ground_truth_new.npy"
    found = placebench("evaluate", gardens / "day_right", gardens / "night_right", "--ground-truth", source,
                       "--adapters", "sad", "-o", tmp_path / "report", cwd=tmp_path)
    assert found.returncode == 1
    assert str(source) in found.stderr and "rows 198, 199" in found.stderr and "out_of_range: clip" in found.stderr
    assert not (tmp_path / "report").exists()
    assert not (tmp_path / "report.work" / "results").exists()


def test_evaluate_refuses_an_unknown_adapter(tmp_path):
    folder = tmp_path / "images"
    folder.mkdir()
    found = placebench("evaluate", folder, folder, "--frame-sync", 1, "--adapters", "nosuch", "-o",
                       tmp_path / "report", cwd=tmp_path)
    assert found.returncode == 1 and "nosuch" in found.stderr
    assert not (tmp_path / "report").exists()
