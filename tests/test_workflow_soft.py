"""Soft ground truth and UTM-named images through a real Snakemake run.

Four tiny benchmarks of image folders that the test writes with OpenCV, in one workflow run:
frame-synchronised folders with and without a soft tolerance, and a UTM-named database/queries
set with the default 25 m radius and with a 40 m soft radius. Every query image is a copy of one
database image, so SAD matches that image with score 0 (one threshold accepts every match) and
each query's outcome is known from the definition; the expected figures are counted by hand
below. A soft-only match is neither correct nor a false positive: precision counts only the
other matches, recall is unchanged (docs/metrics.md, "Soft ground truth").
"""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml

from workflow_helpers import snakemake

FULL = "full"
N_FRAMES = 12
# query q shows database image SHOWN[q]: 0..5 the same frame (correct), 6..8 two frames on (within
# the soft tolerance 2, outside the hard tolerance 0), 9..11 five frames back (wrong either way)
SHOWN = [0, 1, 2, 3, 4, 5, 8, 9, 10, 4, 5, 6]

# UTM: database image i at 500000 + 10 i m east; query (east offset of its position, database
# image it shows): distances to the shown image 0, 0, 0, 30, 40 and 70 m
DB_EAST = [10 * i for i in range(8)]
UTM_QUERIES = [(0, 0), (20, 2), (40, 4), (70, 4), (10, 5), (0, 7)]
ZONE_EAST, NORTH = 500000.0, 4000000.0


def noise(rng) -> np.ndarray:
    return rng.integers(0, 256, size=(32, 64), dtype=np.uint8)


def write_frame_sync(folder):
    rng = np.random.default_rng(11)
    images = [noise(rng) for _ in range(N_FRAMES)]
    for side in ("db", "query"):
        (folder / side).mkdir(parents=True)
    for i, image in enumerate(images):
        assert cv2.imwrite(str(folder / "db" / f"image{i:03d}.png"), image)
    for q, shown in enumerate(SHOWN):
        assert cv2.imwrite(str(folder / "query" / f"image{q:03d}.png"), images[shown])


def utm_name(east: float, tag: str) -> str:
    return f"@{ZONE_EAST + east:.2f}@{NORTH:.2f}@10@S@{tag}@.jpg"


def write_utm(folder):
    rng = np.random.default_rng(12)
    images = [noise(rng) for _ in DB_EAST]
    for side in ("database", "queries"):
        (folder / side).mkdir(parents=True)
    for i, (east, image) in enumerate(zip(DB_EAST, images)):
        assert cv2.imwrite(str(folder / "database" / utm_name(east, f"db{i}")), image)
    for q, (east, shown) in enumerate(UTM_QUERIES):
        assert cv2.imwrite(str(folder / "queries" / utm_name(east, f"q{q}")), images[shown])


def definition(name, dataset, traversals, ground_truth):
    db, query = traversals
    return {
        "name": name, "title": name, "dataset": dataset,
        "traversals": {db: {"images": db}, query: {"images": query}},
        "ground_truth": ground_truth,
        "protocols": {"pair": {"kind": "season_pairs", "pairs": [[db, query]], "ranked": True}},
        "adapters": ["sad"],
        "statistics": {"resamples": 50},
    }


BENCHMARKS = {
    "sync-hard": definition("sync-hard", "sync", ("db", "query"), {"kind": "frame_sync", "tolerance_frames": 0}),
    "sync-soft": definition("sync-soft", "sync", ("db", "query"),
                            {"kind": "frame_sync", "tolerance_frames": 0, "soft_tolerance_frames": 2}),
    "utm-hard": definition("utm-hard", "utm", ("database", "queries"), {"kind": "utm"}),
    "utm-soft": definition("utm-soft", "utm", ("database", "queries"), {"kind": "utm", "soft_radius_m": 40}),
}


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    root = tmp_path_factory.mktemp("soft")
    write_frame_sync(root / "data" / "sync")
    write_utm(root / "data" / "utm")
    (root / "config").mkdir()
    (root / "benchmarks").mkdir()
    for name, spec in BENCHMARKS.items():
        (root / "benchmarks" / f"{name}.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    config = {"benchmarks": [f"benchmarks/{name}.yaml" for name in BENCHMARKS],
              "data": {"sync": str(root / "data" / "sync"), "utm": str(root / "data" / "utm")},
              "reports": "reports"}
    (root / "config" / "config.yaml").write_text(yaml.safe_dump(config))
    result = snakemake(root, "all")
    assert result.returncode == 0, result.stderr[-4000:]
    return root


def full_row(project, name):
    table = pd.read_csv(project / "results" / "tables" / name / "metrics.csv")
    rows = table[(table["adapter"] == "sad") & (table["view"] == FULL)]
    assert len(rows) == 1
    return rows.iloc[0]


# by hand: (precision of the one PR point = match accuracy, recall@1, soft-only matches)
EXPECTED = {
    # 12 matches, 6 correct
    "sync-hard": (6 / 12, 6 / 12, None),
    # the 3 soft-only matches (queries 6..8) leave precision: 6 correct of 9 judged
    "sync-soft": (6 / 9, 6 / 12, 3),
    # default radius 25 m: queries 0..2 correct (0 m), 3..5 wrong (30, 40, 70 m)
    "utm-hard": (3 / 6, 3 / 6, None),
    # soft radius 40 m (inclusive): queries 3 and 4 soft-only, 3 correct of 4 judged
    "utm-soft": (3 / 4, 3 / 6, 2),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_precision_and_recall_with_and_without_soft_truth(project, name):
    precision, recall, soft_only = EXPECTED[name]
    row = full_row(project, name)
    assert row["n_queries"] == row["n_positive"] == row["n_matched"]
    assert row["match_accuracy"] == pytest.approx(precision, abs=1e-6)
    assert row["recall_at_1"] == pytest.approx(recall, abs=1e-6)
    # every score is 0: one PR point, so AUC-PR = its recall times its precision
    assert row["auc_pr"] == pytest.approx(recall * precision, abs=1e-6)
    if soft_only is None:
        assert "n_soft_only" not in row.index
    else:
        assert row["n_soft_only"] == soft_only
    curve = pd.read_csv(project / "results" / "tables" / name / "curves.csv")
    curve = curve[(curve["adapter"] == "sad") & (curve["view"] == FULL)]
    assert curve["precision"].tolist() == pytest.approx([precision], abs=1e-6)
    assert curve["recall"].tolist() == pytest.approx([recall], abs=1e-6)


def test_per_query_outcomes_mark_the_soft_only_matches(project):
    queries = pd.read_parquet(project / "results" / "tables" / "sync-soft" / "queries.parquet")
    full = queries[(queries["adapter"] == "sad") & (queries["view"] == FULL)].sort_values("query")
    assert full["soft_only"].tolist() == [False] * 6 + [True] * 3 + [False] * 3
    assert full["correct"].tolist() == [True] * 6 + [False] * 6
    # what the report's intervals and paired tests resample: the same soft-aware figures
    from placebench.evaluation.metrics import summarise_outcomes
    from placebench.pipeline import outcomes_of_frame

    again = summarise_outcomes(outcomes_of_frame(full))
    assert again["match_accuracy"] == pytest.approx(6 / 9) and again["auc_pr"] == pytest.approx(6 / 9 * 6 / 12)
    hard = pd.read_parquet(project / "results" / "tables" / "sync-hard" / "queries.parquet")
    assert "soft_only" not in hard.columns


def test_leaderboard_and_report_use_and_state_the_soft_truth(project):
    board = pd.read_csv(project / "reports" / "sync-soft" / "leaderboard.csv")
    hard_board = pd.read_csv(project / "reports" / "sync-hard" / "leaderboard.csv")
    auc = [c for c in board.columns if c.lower().startswith("auc")]
    assert auc, board.columns
    assert float(board[auc[0]].iloc[0]) == pytest.approx(0.5 * 6 / 9, abs=1e-3)
    assert float(hard_board[auc[0]].iloc[0]) == pytest.approx(0.5 * 6 / 12, abs=1e-3)
    report = (project / "reports" / "sync-soft" / "report.md").read_text()
    assert "same frame index within ±0 frames" in report
    assert "soft ground truth: same frame index within ±2 frames" in report
    assert "soft ground truth" not in (project / "reports" / "sync-hard" / "report.md").read_text()
    utm = (project / "reports" / "utm-soft" / "report.md").read_text()
    assert "within 25 m" in utm and "soft ground truth: positions within 40 m" in utm


def test_cases_hold_the_soft_truth(project):
    from placebench.truth.groundtruth import read_ground_truth

    case = project / "results" / "cases" / "utm-soft" / "pair" / "database-queries"
    hard, soft = read_ground_truth(case / "gt.parquet"), read_ground_truth(case / "soft.parquet")
    # queries in file-name order: east 0 (q0), 0 (q5), 10 (q4), 20 (q1), 40 (q2), 70 (q3)
    east = [0, 0, 10, 20, 40, 70]
    for q, e in enumerate(east):
        assert hard.true_matches(q).tolist() == [i for i, d in enumerate(DB_EAST) if abs(d - e) <= 25]
        assert soft.true_matches(q).tolist() == [i for i, d in enumerate(DB_EAST) if abs(d - e) <= 40]


# -- Gardens Point through the VPR tutorial's GT.npz ------------------------------------------

GP_TOLERANCE = 8  # the data's README: GTsoft holds the pairs within 8 frames, GThard the identity
GP_PAIR = ("day_right", "night_right")  # the tutorial's database and query


def gardens_definition(name, ground_truth):
    return {**definition(name, "gardens-point", GP_PAIR, ground_truth), "adapters": ["sad", "hog"]}


GARDENS = {
    "gp-hard": gardens_definition("gp-hard", {"kind": "frame_sync", "tolerance_frames": 0}),
    "gp-tutorial": gardens_definition("gp-tutorial", {"kind": "pairs", "file": "ground-truth/vpr-tutorial_GT.npz",
                                                      "format": "vpr-tutorial"}),
    "gp-sync-soft": gardens_definition("gp-sync-soft", {"kind": "frame_sync", "tolerance_frames": 0,
                                                        "soft_tolerance_frames": GP_TOLERANCE}),
}


@pytest.fixture(scope="module")
def gardens(shared_dir, tmp_path_factory):
    root = tmp_path_factory.mktemp("gardens-soft")
    (root / "config").mkdir()
    (root / "benchmarks").mkdir()
    for name, spec in GARDENS.items():
        (root / "benchmarks" / f"{name}.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    config = {"benchmarks": [f"benchmarks/{name}.yaml" for name in GARDENS],
              "data": {"gardens-point": str(shared_dir / "data" / "gardens-point-walking")}, "reports": "reports"}
    (root / "config" / "config.yaml").write_text(yaml.safe_dump(config))
    result = snakemake(root, "all")
    assert result.returncode == 0, result.stderr[-4000:]
    return root


def metrics_of(root, name):
    table = pd.read_csv(root / "results" / "tables" / name / "metrics.csv")
    return table.set_index(["adapter", "view"]).drop(columns=["benchmark"])


@pytest.mark.parametrize("adapter", ["sad", "hog"])
def test_gardens_point_soft_truth_changes_precision_the_documented_way(gardens, adapter):
    from placebench.pipeline import read_matches

    hard = metrics_of(gardens, "gp-hard").loc[(adapter, FULL)]
    soft = metrics_of(gardens, "gp-tutorial").loc[(adapter, FULL)]
    matches = read_matches(gardens / "results" / "matches" / "gp-hard" / "pair" / "day_right-night_right"
                           / adapter / f"{FULL}.parquet")
    gap = np.abs(matches.matched_db_index - np.arange(len(matches)))
    correct = int(np.count_nonzero(gap == 0))
    soft_only = int(np.count_nonzero((gap >= 1) & (gap <= GP_TOLERANCE)))
    assert 0 < soft_only and correct + soft_only < 200  # the soft set matters here, and is not everything
    assert hard["match_accuracy"] == pytest.approx(correct / 200, abs=1e-6)
    assert soft["n_soft_only"] == soft_only
    assert soft["match_accuracy"] == pytest.approx(correct / (200 - soft_only), abs=1e-6)
    assert soft["recall_at_1"] == hard["recall_at_1"] == pytest.approx(correct / 200, abs=1e-6)


def test_the_tutorial_file_is_frame_sync_with_a_soft_tolerance(gardens):
    tutorial, sync = metrics_of(gardens, "gp-tutorial"), metrics_of(gardens, "gp-sync-soft")
    # explicit pairs name no single correct match: top-1-within-D is undefined for the file
    assert tutorial["top1_within_2"].isna().all() and sync["top1_within_2"].notna().all()
    pd.testing.assert_frame_equal(tutorial.drop(columns=["top1_within_2"]), sync.drop(columns=["top1_within_2"]))
