"""The fit stage: an adapter that declares ``fits`` learns from the training data its benchmark
definition names, never from a traversal a case queries; through real Snakemake it is fitted once
and every describe job uses its model."""

from __future__ import annotations

import hashlib
import json
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from tile_helpers import MINI_BENCHMARK, executed_outputs, make_mini_project
from workflow_helpers import snakemake
from plugin_helpers import install_plugin

from placebench.adapters.features import describe_frames, read_features
from placebench.adapters.fit import fit_adapter
from placebench.adapters.registry import registry
from placebench.adapters.testing import check_adapter, synthetic_route
from placebench.adapters.validation import AdapterError
from placebench.data.frametable import FrameTable, read_frame_table, write_frame_table
from placebench.errors import InputError
from placebench.protocols.benchmark import load_benchmark

#: A fitted descriptor: PCA of patch-normalised pixels (each image resized to 16x8, less its mean,
#: divided by its standard deviation), the components signed so that their largest entry is positive.
PCA_ADAPTER = textwrap.dedent('''
    """PCA of patch-normalised pixels; every fit is recorded in $FIT_COUNT_FILE when it is set."""
    import os
    from dataclasses import dataclass

    import cv2
    import numpy as np
    from scipy.spatial.distance import cdist

    from placebench.adapters import DescriptorAdapter


    @dataclass(frozen=True)
    class PCAParams:
        components: int = 6


    def normalised_pixels(images):
        """float64 (N, 128): each image resized to 16x8, patch-normalised, flattened."""
        rows = []
        for image in images:
            small = cv2.resize(np.ascontiguousarray(image), (16, 8), interpolation=cv2.INTER_AREA).astype(np.float64)
            rows.append(((small - small.mean()) / max(small.std(), 1e-9)).ravel())
        return np.stack(rows)


    class PCAPixels(DescriptorAdapter):
        name, label, Params, variants = "pcapixels", "PCA of pixels", PCAParams, {"pcapixels": {}}
        fits = True

        def fit(self, training_images):
            if os.environ.get("FIT_COUNT_FILE"):
                with open(os.environ["FIT_COUNT_FILE"], "a") as log:
                    log.write(f"{len(training_images)}\\n")
            pixels = normalised_pixels(training_images)
            mean = pixels.mean(axis=0)
            _, _, vt = np.linalg.svd(pixels - mean, full_matrices=False)
            components = vt[: self.params.components]
            signs = np.sign(components[np.arange(len(components)), np.abs(components).argmax(axis=1)])
            self.load_model({"mean": mean, "components": components * signs[:, None]})

        def fitted_model(self):
            return {"mean": self.mean, "components": self.components}

        def load_model(self, model):
            self.mean, self.components = model["mean"], model["components"]

        def describe(self, images):
            if not hasattr(self, "components"):
                raise RuntimeError("PCAPixels describes only once fitted")
            return np.stack([self.components @ (row - self.mean) for row in normalised_pixels(images)]).astype(np.float32)

        def compare(self, db_features, query_features, *, n_db):
            return cdist(db_features, query_features).astype(np.float32)
''')


def install_pca_adapter(site: Path, fit_count: Path | None = None) -> dict[str, str]:
    env = install_plugin(site, "pcavpr", PCA_ADAPTER, package=True,
                         entry_points={"placebench.adapters": {"pcapixels": "pcavpr:PCAPixels"}})
    return {**env, **({"FIT_COUNT_FILE": str(fit_count)} if fit_count else {})}


@pytest.fixture
def pca(tmp_path, monkeypatch):
    """The PCA adapter's module, importable and registered in this process."""
    install_pca_adapter(tmp_path / "site")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    import pcavpr

    registry().variants["pcapixels"] = (pcavpr.PCAPixels, {})
    yield pcavpr
    del registry().variants["pcapixels"]


def write_table(path: Path, images: np.ndarray) -> Path:
    n = len(images)
    write_frame_table(FrameTable(images, np.arange(n), np.arange(n, dtype=float), np.array(["x"] * n, dtype=object)),
                      path)
    return path


def by_hand_pca(pixels: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean, top-k eigenvectors of the covariance as rows, each signed so its largest entry is positive)."""
    mean = pixels.mean(axis=0)
    values, vectors = np.linalg.eigh(np.cov(pixels - mean, rowvar=False))
    top = vectors[:, np.argsort(values)[::-1][:k]].T
    return mean, top * np.sign(top[np.arange(k), np.abs(top).argmax(axis=1)])[:, None]


def test_the_pca_adapter_passes_the_contract_kit(pca):
    check_adapter(pca.PCAPixels)


def test_a_fitted_model_is_written_with_its_provenance_and_describe_uses_it(pca, tmp_path):
    training = write_table(tmp_path / "dusk.parquet", synthetic_route(30, seed=11))
    fit_adapter("pcapixels", [training], out=tmp_path / "model")
    record = json.loads((tmp_path / "model" / "model.json").read_text())
    assert record["describer"] == "pcapixels" and record["parameters"] == {"components": 6}
    assert record["training"][0]["frames"] == str(training) and record["training"][0]["n_frames"] == 30
    mean, components = by_hand_pca(pca.normalised_pixels(synthetic_route(30, seed=11)), 6)
    np.testing.assert_allclose(np.load(tmp_path / "model" / "mean.npy"), mean, atol=1e-12)
    np.testing.assert_allclose(np.load(tmp_path / "model" / "components.npy"), components, atol=1e-8)

    images = synthetic_route(9, seed=3)
    frames = write_table(tmp_path / "summer.parquet", images)
    with pytest.raises(AdapterError, match="must be fitted on training images before it describes"):
        describe_frames("pcapixels", frames, out=tmp_path / "unfitted", windows=["full"])
    describe_frames("pcapixels", frames, out=tmp_path / "f", windows=["full", "x8-56"], model=tmp_path / "model")
    for window, crop in (("full", images), ("x8-56", images[:, :, 8:56])):
        found = read_features(tmp_path / "f" / f"{window}.npy", n_frames=9)
        expected = (pca.normalised_pixels(crop) - mean) @ components.T
        np.testing.assert_allclose(found.rows, expected, rtol=1e-5, atol=1e-5)
        assert found.provenance["model"] == {
            "folder": str(tmp_path / "model"),
            "sha256": hashlib.sha256((tmp_path / "model" / "model.json").read_bytes()).hexdigest()}
    (tmp_path / "model" / "model.json").write_text(json.dumps({**record, "parameters": {"components": 3}}))
    with pytest.raises(InputError, match=re.escape(str(tmp_path / "model" / "model.json")) +
                       ": is the model of 'pcapixels' with parameters {'components': 3}"):
        describe_frames("pcapixels", frames, out=tmp_path / "g", windows=["full"], model=tmp_path / "model")


def _definition(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "mini.yaml"
    path.write_text(yaml.safe_dump({**MINI_BENCHMARK, **changes}, sort_keys=False))
    return path


def test_training_data_is_named_in_the_definition_and_never_a_traversal_a_case_queries(pca, tmp_path):
    adapters = ["pcapixels", "seq(pcapixels)", "sad"]
    bench = load_benchmark(_definition(tmp_path, adapters=adapters, training={"traversals": ["dusk"]}))
    assert bench.training == {"name": "dusk", "traversals": ["dusk"], "rate": "1fps", "dataset": None, "sources": {}}
    # winter is the query of seasons/summer-winter; summer the query of the alternate split
    for traversal, case in (("winter", "seasons/summer-winter"), ("summer", "alternate/summer-o1of2")):
        path = _definition(tmp_path, adapters=adapters, training={"traversals": [traversal]})
        with pytest.raises(InputError, match=re.escape(f"{path}: training traversal '{traversal}' is the query "
                                                       f"traversal of case(s) {case}")):
            load_benchmark(path)
    path = _definition(tmp_path, adapters=adapters, training={"traversals": ["autumn"]})
    with pytest.raises(InputError, match=re.escape(f"{path}: training names unknown traversal 'autumn'")):
        load_benchmark(path)
    path = _definition(tmp_path, adapters=adapters)
    with pytest.raises(InputError, match=re.escape(f"{path}: adapter(s) pcapixels, seq(pcapixels) must be fitted")):
        load_benchmark(path)
    # a fitted adapter closes loops on a sequence it did not learn from (tests/test_fitted_workflow.py)
    path = _definition(tmp_path, adapters=adapters, training={"traversals": ["dusk"]},
                       loop_closure={"sequences": [["summer"]], "adapters": ["pcapixels"]})
    assert load_benchmark(path).loop_closure["adapters"] == ["pcapixels"]


def test_a_run_fits_once_on_the_training_traversal_and_every_describe_job_uses_the_model(
        embedded_mini_dataset, tmp_path):
    benchmark = {**MINI_BENCHMARK, "adapters": ["pcapixels", "seq(pcapixels)", "sad"],
                 "training": {"traversals": ["dusk"]}}
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=4096, benchmark=benchmark)
    fit_count = tmp_path / "fits.txt"
    result = snakemake(root, "all", env=install_pca_adapter(tmp_path / "site", fit_count))
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert executed_outputs(output, "fit") == ["results/models/mini/dusk/pcapixels"]
    dusk = read_frame_table(root / "results" / "frames" / "mini" / "dusk" / "1fps.parquet")
    assert fit_count.read_text().split() == [str(len(dusk))]  # one fit, on every dusk frame
    model = root / "results" / "models" / "mini" / "dusk" / "pcapixels"
    model_sha = hashlib.sha256((model / "model.json").read_bytes()).hexdigest()
    import sys

    sys.path.insert(0, str(tmp_path / "site"))
    try:
        import pcavpr
    finally:
        sys.path.remove(str(tmp_path / "site"))
    mean, components = by_hand_pca(pcavpr.normalised_pixels(dusk.images), 6)
    np.testing.assert_allclose(np.load(model / "components.npy"), components, atol=1e-8)
    described = sorted(executed_outputs(output, "describe"))
    assert described == sorted(f"results/features/mini/{t}/{rate}/{d}" for t, rate in (
        ("summer", "1fps"), ("winter", "1fps"), ("summer", "12fps")) for d in ("pcapixels", "sad"))
    for folder in described:
        if folder.endswith("pcapixels"):
            for record in (root / folder).glob("*.json"):
                assert json.loads(record.read_text())["model"]["sha256"] == model_sha, record
    winter = read_frame_table(root / "results" / "frames" / "mini" / "winter" / "1fps.parquet")
    found = read_features(root / "results" / "features" / "mini" / "winter" / "1fps" / "pcapixels" / "full.npy")
    np.testing.assert_allclose(found.rows, (pcavpr.normalised_pixels(winter.images) - mean) @ components.T,
                               rtol=1e-4, atol=1e-4)
    matches = root / "results" / "matches" / "mini" / "seasons" / "summer-winter"
    assert len(list((matches / "pcapixels").glob("*.parquet"))) == len(list((matches / "seq-pcapixels").glob("*.parquet"))) == 7
    _check_report_and_costs_of_the_fit(root, n_training=len(dusk))


def _check_report_and_costs_of_the_fit(root: Path, *, n_training: int) -> None:
    """The report says what pcapixels was trained on, its fit job's time is in the cost record and
    the site, and the paper's tables hold the run's own figures."""
    import pandas as pd

    from placebench.reporting.costs import read_job_benchmark

    report = (root / "reports" / "mini" / "report.md").read_text()
    trained = report.split("## Trained on")[1].split("\n## ")[0]
    assert f"dusk of dataset embedded ({n_training} frames at 1fps)" in trained and "no query traversal was used for training" in trained
    assert "| PCA of pixels" in trained and "PCA of pixels, seq(PCA of pixels)" in trained
    fit_job = read_job_benchmark(root / "logs" / "benchmarks" / "models" / "mini" / "dusk" / "pcapixels.tsv")
    costs = json.loads((root / "results" / "costs" / "mini.json").read_text())["adapters"]
    for adapter in ("pcapixels", "seq-pcapixels"):  # seq(pcapixels) describes, so fits, with pcapixels
        assert costs[adapter]["fit_seconds"] == fit_job["wall_s"] > 0
        assert costs[adapter]["fit_peak_memory_mb"] == fit_job["max_rss_mb"]
    assert costs["sad"]["fit_seconds"] is None and costs["sad"]["fit_peak_memory_mb"] is None
    assert "fit time (s)" in (root / "site" / "mini" / "index.html").read_text()
    metrics = pd.read_parquet(root / "results" / "tables" / "mini" / "metrics.parquet")

    def figure(protocol, pair, adapter, view):
        rows = metrics[(metrics["protocol"] == protocol) & (metrics["pair"] == pair) & (metrics["adapter"] == adapter)
                       & (metrics["view"] == view)]
        assert len(rows) == 1
        return 100 * float(rows["top1_within_2"].iloc[0])

    # Table 2: the single-image methods (seqslam and seq(...) search sequences), one variant each
    table2 = pd.read_parquet(root / "reports" / "mini" / "paper" / "table2-seasons.parquet")
    assert list(table2["method"]) == ["PCA of pixels", "SAD"] and list(table2["variant"]) == ["pcapixels", "sad"]
    for row in table2.itertuples():
        assert row.percent == pytest.approx(figure("seasons", row.pair, row.variant, "offset40"))
    # Table 3: every adapter on the split of summer at 12 fps, a 3 s step: 36 frames
    table3 = pd.read_parquet(root / "reports" / "mini" / "paper" / "table3.parquet")
    assert list(table3["adapter"]) == ["PCA of pixels", "seq(PCA of pixels)", "SAD"]
    assert set(table3["step (frames)"]) == {36}
    for row, adapter in zip(table3.to_dict("records"), ("pcapixels", "seq-pcapixels", "sad")):
        assert row["1/2"] == pytest.approx(figure("alternate", "summer-o1of2", adapter, "full"))


WALK = {"name": "walk", "title": "A walk", "dataset": "walk",
        "traversals": {"a": {"images": "a"}, "b": {"images": "b"}},
        "ground_truth": {"kind": "frame_sync", "tolerance_frames": 0},
        "protocols": {"p": {"kind": "season_pairs", "pairs": [["a", "b"]], "ranked": True}},
        "adapters": ["pcapixels"]}


def _walk_definition(folder: Path, training: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "walk.yaml"
    path.write_text(yaml.safe_dump({**WALK, "training": training}, sort_keys=False))
    return path


def _walk_project(root: Path, training: dict) -> Path:
    """A benchmark of two 10-image folders whose training data is ``training``."""
    import cv2

    rng = np.random.default_rng(3)
    for side in ("a", "b"):
        folder = root / "walk" / side
        folder.mkdir(parents=True)
        for i in range(10):
            cv2.imwrite(str(folder / f"Image{i:03d}.png"), rng.integers(0, 256, (32, 64), dtype=np.uint8))
    _walk_definition(root / "benchmarks", training)
    (root / "config").mkdir()
    (root / "config" / "config.yaml").write_text(yaml.safe_dump({
        "benchmarks": ["benchmarks/walk.yaml"], "data": {"walk": "walk", "embedded": "resources/embedded"},
        "embedded": {"seed": 7, "duration_s": 6}, "reports": "reports"}))
    return root


ELSEWHERE = {"name": "elsewhere", "dataset": "embedded", "sources": {"training": {"video": "training.mp4"}},
             "traversals": ["training"], "fps": 2}


def test_training_data_of_another_dataset_is_given_with_its_files(pca, tmp_path):
    bench = load_benchmark(_walk_definition(tmp_path, ELSEWHERE))
    assert bench.traversal_source("training") == ({"video": "training.mp4"}, "embedded")
    assert bench.traversal_source("a") == ({"images": "a"}, "walk")
    path = _walk_definition(tmp_path, {**ELSEWHERE, "traversals": ["autumn"]})
    with pytest.raises(InputError, match=re.escape(f"{path}: training names traversal(s) autumn of dataset "
                                                   "'embedded' that its sources do not give")):
        load_benchmark(path)
    path = _walk_definition(tmp_path, {**ELSEWHERE, "sources": {"a": {"video": "a.mp4"}}, "traversals": ["a"]})
    with pytest.raises(InputError, match="have the name of a traversal of the benchmark"):
        load_benchmark(path)
    path = _walk_definition(tmp_path, {"traversals": ["training"], "dataset": "embedded"})
    with pytest.raises(InputError, match="sources"):
        load_benchmark(path)


def test_a_run_fits_on_the_embedded_training_traversal_of_another_benchmarks_dataset(tmp_path):
    root = _walk_project(tmp_path / "project", ELSEWHERE)
    env = install_pca_adapter(tmp_path / "site")
    result = snakemake(root, "results/models/walk/elsewhere/pcapixels", env=env)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    # the embedded dataset's training traversal alone is rendered (6 s, 150 frames at 25 fps), and its frames
    # are taken at 2 fps: FFmpeg's fps filter gives the output times 0, 0.5, ..., 6.0 s, the last one the
    # nearest to the last frame (5.96 s), so 13 frames (as 173.8 s at 1 fps gives 175)
    assert sorted(executed_outputs(output, "embedded_training")) == [
        "resources/embedded/training.gps.csv", "resources/embedded/training.json", "resources/embedded/training.mp4"]
    assert executed_outputs(output, "embedded_dataset") == []
    record = json.loads((root / "results/models/walk/elsewhere/pcapixels/model.json").read_text())
    assert [(t["frames"], t["n_frames"]) for t in record["training"]] == [("results/frames/walk/training/2fps.parquet", 13)]
    assert read_frame_table(root / "results/frames/walk/training/2fps.parquet").recipe["source"].endswith(
        "resources/embedded/training.mp4")

    # training data from a dataset that is not configured: the benchmark is skipped, saying why
    _walk_definition(root / "benchmarks", {**ELSEWHERE, "dataset": "elsewhere-photos"})
    skipped = snakemake(root, "-n", "all", env=env)
    assert ("skipping benchmark 'walk': its training data comes from dataset 'elsewhere-photos', which is not "
            "configured (set data.elsewhere-photos in the config)") in skipped.stderr
