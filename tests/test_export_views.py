"""``placebench export-views`` and the round trip it serves: the exported images described and
matched outside the workflow, brought back, scored by the workflow on every view of the
viewpoint test, give the numbers of the adapters that made them."""

import subprocess
import sys

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml

from placebench.adapters.descriptors import image_set_digest
from placebench.adapters.registry import make_adapter
from placebench.cli import matches_csv
from placebench.protocols.views import VIEWS
from workflow_helpers import REPO, snakemake

PLACEBENCH = [sys.executable, "-m", "placebench.cli"]


def read_set(folder):
    files = sorted(folder.glob("*.png"))
    return np.stack([cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files])


@pytest.fixture(scope="module")
def corridor(request):
    return request.getfixturevalue("shared_dir") / "data" / "corridor"


def test_exported_views_round_trip_through_the_workflow(corridor, tmp_path):
    views = tmp_path / "views"
    found = subprocess.run([*PLACEBENCH, "export-views", str(REPO / "benchmarks/corridor.yaml"), "--data",
                            str(corridor), "-o", str(views)], capture_output=True, text=True)
    assert found.returncode == 0, found.stderr
    manifest = pd.read_csv(views / "manifest.csv")
    assert sorted(set(manifest["view"])) == sorted(VIEWS) and len(manifest) == 2 * len(VIEWS)
    assert set(manifest["n_images"]) == {111}
    widths = manifest.set_index(["view", "side"])["width"]
    assert widths["full", "db"] == 64 and widths["crop48-s2", "query"] == 48 and widths["offset40", "db"] == 38

    # outside the workflow: HOG descriptors and SAD matches of the exported PNGs
    hog, sad = make_adapter("hog"), make_adapter("sad")
    descriptors, matches = views / "descriptors", tmp_path / "matches"
    matches.mkdir()
    for row in manifest.itertuples():
        images = read_set(views / row.protocol / row.pair / row.view / row.side)
        assert image_set_digest(images) == row.digest
        np.save(views / row.descriptors, hog.describe(images))
    for row in pd.read_csv(views / "matches.csv").itertuples():
        folder = views / row.protocol / row.pair / row.view
        found_matches = sad.match(read_set(folder / "db"), read_set(folder / "query"))
        (matches / row.matches).write_text(matches_csv(found_matches))

    bench = yaml.safe_load((REPO / "benchmarks/corridor.yaml").read_text())
    bench["adapters"] = ["hog", "precomputed", "seq(hog)", "seq(precomputed)", "sad", "precomputed-matches"]
    project = tmp_path / "project"
    (project / "benchmarks").mkdir(parents=True)
    (project / "config").mkdir()
    (project / "benchmarks/corridor.yaml").write_text(yaml.safe_dump(bench, sort_keys=False))
    (project / "config/config.yaml").write_text(yaml.safe_dump(
        {"benchmarks": ["benchmarks/corridor.yaml"], "data": {"corridor": str(corridor)}, "reports": "reports"}))
    result = snakemake(project, "all", env={"PLACEBENCH_DESCRIPTORS": str(descriptors),
                                            "PLACEBENCH_MATCHES": str(matches)})
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = pd.read_csv(project / "results/tables/corridor/metrics.csv").set_index(["adapter", "view"])
    numbers = ["auc_pr", "recall_at_100_precision", "f1_max", "recall_at_1", "match_accuracy", "n_matched"]
    for made, brought in (("hog", "precomputed"), ("seq-hog", "seq-precomputed"), ("sad", "precomputed-matches")):
        for view in VIEWS:
            assert metrics.loc[(brought, view), numbers].tolist() == metrics.loc[(made, view), numbers].tolist(), \
                (made, view)
    # the descriptors carry the ranking too; a matches CSV holds the match alone
    assert metrics.loc[("precomputed", "full"), "recall_at_5"] == metrics.loc[("hog", "full"), "recall_at_5"]
    assert np.isnan(metrics.loc[("precomputed-matches", "full"), "recall_at_5"])


def test_export_views_of_a_missing_dataset_names_it(tmp_path):
    found = subprocess.run([*PLACEBENCH, "export-views", str(REPO / "benchmarks/corridor.yaml"), "--data",
                            str(tmp_path / "absent"), "-o", str(tmp_path / "views")], capture_output=True, text=True)
    assert found.returncode == 1 and str(tmp_path / "absent") in found.stderr
    assert not (tmp_path / "views").exists()
