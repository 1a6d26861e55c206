"""The workflow on the real data beside the project (skipped when ../shared is absent).

A reduced configuration of the paper experiments: the Nordland summer/winter thumbnails with the
faithful SeqSLAM, a single-image baseline and one sequence-search variant, the Corridor dataset
and the real camera clip. The faithful SeqSLAM's numbers must agree with the original's
yardsticks (../shared/golden/README.md): the fraction of matched queries within +-1 frame on the
full images and on every crop shift.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from workflow_helpers import REPO, snakemake

# ../shared/golden/README.md
YARDSTICKS = {"full": 0.649, "crop48-s0": 0.637, "crop48-s1": 0.595, "crop48-s2": 0.461, "crop48-s4": 0.243,
              "crop48-s6": 0.120}


@pytest.fixture(scope="module")
def real_run(tmp_path_factory, request):
    shared = request.getfixturevalue("shared_dir")
    root = tmp_path_factory.mktemp("real")
    (root / "benchmarks").mkdir()
    nordland = yaml.safe_load((REPO / "benchmarks/nordland-64x32.yaml").read_text())
    nordland["adapters"] = ["seqslam", "sad", "seq(hog)", "seqslam-no-contrast", "seqslam-no-patchnorm"]
    nordland["experiments"] = {"ablation": nordland["experiments"]["ablation"]}
    nordland["loop_closure"] = {"sequences": [["summer", "winter"]], "adapters": ["sad"], "exclusion_frames": 60}
    (root / "benchmarks/nordland.yaml").write_text(yaml.safe_dump(nordland, sort_keys=False))
    # the shipped definitions with their image-difference adapters: the learned ones (and the embedded
    # training traversal the clip's learn from) are exercised on real data by their own tests
    for name, adapters in (("corridor", ["seqslam", "sad", "hog", "seq(sad)", "seq(hog)"]), ("gopro-clip", ["sad", "hog"])):
        spec = yaml.safe_load((REPO / f"benchmarks/{name}.yaml").read_text())
        spec["adapters"] = adapters
        spec.pop("training", None)
        (root / f"benchmarks/{name}.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    data = shared / "data"
    config = {
        "benchmarks": ["benchmarks/nordland.yaml", "benchmarks/corridor.yaml", "benchmarks/gopro-clip.yaml"],
        "data": {"nordland-64x32": str(data / "nordland-64x32"), "nordland-gps": str(data / "nordland-gps"),
                 "corridor": str(data / "corridor"), "gopro-clip": str(data / "video")},
        "reports": "reports",
    }
    (root / "config").mkdir()
    (root / "config/config.yaml").write_text(yaml.safe_dump(config))
    result = snakemake(root, "all")
    assert result.returncode == 0, result.stderr[-4000:]
    return root


def test_faithful_seqslam_meets_the_original_yardsticks(real_run):
    metrics = pd.read_csv(real_run / "results/tables/nordland-64x32/metrics.csv")
    seqslam = metrics[(metrics["adapter"] == "seqslam") & (metrics["pair"] == "summer-winter")]
    for view, expected in YARDSTICKS.items():
        found = seqslam[seqslam["view"] == view]["match_accuracy"].item()
        assert found == pytest.approx(expected, abs=0.006), view
    assert (seqslam["n_matched"] == 1778).all()


def test_sequence_search_beats_single_images_across_seasons(real_run):
    metrics = pd.read_csv(real_run / "results/tables/nordland-64x32/metrics.csv")
    full = metrics[metrics["view"] == "full"].set_index("adapter")
    # the first paper's central result: single images fail across summer and winter, sequences do not
    assert full.loc["seqslam", "auc_pr"] > 3 * full.loc["sad", "auc_pr"]
    assert full.loc["seq-hog", "recall_at_1"] > full.loc["sad", "recall_at_1"]


def test_reports_of_every_real_benchmark(real_run):
    for name in ("nordland-64x32", "corridor", "gopro-clip"):
        report = (real_run / f"reports/{name}/report.md").read_text()
        assert "## Leaderboard" in report and "## Provenance" in report
    nordland = (real_run / "reports/nordland-64x32/report.md").read_text()
    assert "## Route map" in nordland
    corridor = pd.read_csv(real_run / "results/tables/corridor/metrics.csv")
    full = corridor[corridor["view"] == "full"].set_index("adapter")
    # 111 reference images, about 5 true ones per query: chance is about 0.05
    assert (full["recall_at_1"] > 0.3).all(), full["recall_at_1"]
    assert full["top1_within_2"].isna().all()  # explicit pairs name no single correct match
    gopro = pd.read_csv(real_run / "results/tables/gopro-clip/metrics.csv")
    assert set(gopro["pair"]) == {f"clip-o{k}" for k in ("1of6", "1of3", "1of2", "2of3", "5of6")}
    # 4 or 3 database frames 90 source frames apart (tests/test_alternate_split.py)
    assert set(gopro["n_queries"]) == {3, 4} and gopro["top1_within_2"].notna().all()


def test_ablation_contradicts_the_paper_on_summer_winter(real_run):
    # Sünderhauf et al. 2013, §C: disabling patch normalisation should hurt most; on this subset,
    # without it recall@1 rises (the original OpenSeqSLAM gives the same, 0.705 match accuracy)
    metrics = pd.read_csv(real_run / "results/tables/nordland-64x32/metrics.csv")
    full = metrics[(metrics["view"] == "full") & (metrics["pair"] == "summer-winter")].set_index("adapter")
    assert full.loc["seqslam-no-patchnorm", "recall_at_1"] > full.loc["seqslam", "recall_at_1"]
    assert full.loc["seqslam-no-patchnorm", "match_accuracy"] == pytest.approx(0.705, abs=0.0006)
    report = (real_run / "reports/nordland-64x32/report.md").read_text()
    section = report.split("## Experiment: Ablation of contrast enhancement and patch normalisation", 1)[1]
    section = section.split("\n## ", 1)[0]
    assert "Claim (Sünderhauf, Neubert and Protzel 2013, §C" in section
    assert "This run CONTRADICTS the claim" in section


def test_lowry_figures_follow_the_strict_rule(real_run):
    metrics = pd.read_csv(real_run / "results/tables/nordland-64x32/metrics.csv")
    offset = metrics[(metrics["view"] == "offset40") & (metrics["pair"] == "summer-winter")].set_index("adapter")
    matches = pd.read_parquet(real_run / "results/matches/nordland-64x32/seasons/summer-winter/seqslam/offset40.parquet")
    # both seasons hold the same 1,788 frames: query q's correct match is database position q, its
    # true matches q - 1 .. q + 1; within D = 2 of the correct match, not of any true match (D + 1)
    matched = matches["matched_db_index"].to_numpy()
    gap = np.abs(matched - np.arange(len(matched)))
    strict, loose = np.mean((matched >= 0) & (gap <= 2)), np.mean((matched >= 0) & (gap <= 3))
    assert offset.loc["seqslam", "top1_within_2"] == pytest.approx(strict, abs=1e-6)
    assert strict < loose
    report = (real_run / "reports/nordland-64x32/report.md").read_text()
    assert "These figures follow the strict rule" in report
