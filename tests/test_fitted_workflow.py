"""Loop closure and example matches of an adapter that fits and declares its own input (96x48
colour), through real Snakemake: the loop-closure job loads the model the fit job wrote and
describes the sequence's frames at that input; the example pictures show that input's frames and
the report links them."""

from __future__ import annotations

import hashlib
import json
import re

import numpy as np
import pandas as pd
import pytest
import yaml
from fitted_plugin import INPUT_NAME, by_hand_features, install_colour_pca, registered_colour_pca
from scipy.spatial.distance import cdist
from tile_helpers import MINI_BENCHMARK, executed_outputs, make_mini_project
from workflow_helpers import snakemake

from placebench.data.frametable import read_frame_table
from placebench.data.gps import local_xy
from placebench.errors import InputError
from placebench.evaluation import metrics
from placebench.evaluation.loops import loop_closure_proposals, loop_ground_truth
from placebench.protocols.benchmark import load_benchmark

BENCHMARK = {
    **MINI_BENCHMARK,
    "adapters": ["sad", "colourpca"],
    "training": {"traversals": ["dusk"]},
    "loop_closure": {"sequences": [["summer", "winter"]], "adapters": ["colourpca", "sad"], "exclusion_frames": 5},
    "examples": {"adapters": ["colourpca", "sad"], "queries": 3},
}


def test_a_fitted_adapter_closes_loops_on_its_own_input_and_its_example_matches_are_in_the_report(
        embedded_mini_dataset, tmp_path):
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=4096, benchmark=BENCHMARK)
    env = install_colour_pca(tmp_path / "site")
    result = snakemake(root, "-p", "reports/mini/report.md", env=env)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert executed_outputs(output, "fit") == ["results/models/mini/dusk/colourpca"]

    frames = root / "results" / "frames" / "mini"
    dusk, summer, winter = (read_frame_table(frames / t / f"1fps-{INPUT_NAME}.parquet") for t in ("dusk", "summer", "winter"))
    assert summer.images.shape[1:] == (48, 96, 3)
    # the loop-closure metrics from features computed by hand: PCA fitted on dusk, of summer then winter
    features = by_hand_features(dusk.images, np.concatenate([summer.images, winter.images]))
    distances = cdist(features, features)
    with registered_colour_pca(tmp_path / "registered"):
        bench = load_benchmark(root / "benchmarks" / "mini.yaml")
    positions = [root / "results" / "positions" / "mini" / t / "1fps.parquet" for t in ("summer", "winter")]
    xy, radius = bench.truth.loop_places([summer, winter], positions)
    truth = loop_ground_truth(xy, radius_m=radius, exclusion_frames=5)
    curve = metrics.pr_curve(loop_closure_proposals(distances, exclusion_frames=5), truth)
    row = pd.read_parquet(root / "results" / "loops" / "mini" / "summer+winter" / "colourpca.parquet").iloc[0]
    assert row["n_frames"] == len(summer) + len(winter)
    assert row["frames_with_revisit"] == curve.n_positive > 0
    assert row["auc_pr"] == pytest.approx(metrics.auc_pr(curve), abs=1e-9)
    assert (root / "reports" / "mini" / "loops" / "summer+winter-colourpca.png").read_bytes().startswith(b"\x89PNG")

    # the pictures show the 96x48 colour frames, for both adapters, and the report links them
    commands = [line for line in output.splitlines() if " example-matches " in line]
    assert len(commands) == 2 and all(f"1fps-{INPUT_NAME}.parquet" in line for line in commands), commands
    report = (root / "reports" / "mini" / "report.md").read_text()
    assert "## Example matches" in report
    for adapter in ("colourpca", "sad"):
        picture = root / "reports" / "mini" / "examples" / "seasons" / "summer-winter" / f"{adapter}.png"
        assert picture.read_bytes().startswith(b"\x89PNG")
        assert f"examples/seasons/summer-winter/{adapter}.png" in report
    assert "](examples/seasons/summer-winter/colourpca.png)" in report

    # every picture is a declared output, and a second run has nothing to do
    untracked = snakemake(root, "--list-untracked", env=env)
    assert untracked.returncode == 0, untracked.stderr[-3000:]
    assert [line for line in (untracked.stdout + untracked.stderr).splitlines()
            if "/examples/" in line or "/loops/" in line] == []
    rerun = snakemake(root, "-n", "reports/mini/report.md", env=env)
    assert "Nothing to be done" in rerun.stdout + rerun.stderr


def test_a_fitted_loop_closure_adapter_is_fitted_even_when_no_case_runs_it(embedded_mini_dataset, tmp_path):
    benchmark = {**BENCHMARK, "adapters": ["sad"], "loop_closure": {**BENCHMARK["loop_closure"],
                                                                    "adapters": ["colourpca"]},
                 "examples": {"adapters": ["sad"]}}
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=4096, benchmark=benchmark)
    result = snakemake(root, "-n", "results/loops/mini/summer+winter/colourpca.parquet",
                       env=install_colour_pca(tmp_path / "site"))
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert executed_outputs(output, "fit") == ["results/models/mini/dusk/colourpca"]
    assert sorted(executed_outputs(output, "frames_input")) == [
        f"results/frames/mini/{t}/1fps-{INPUT_NAME}.parquet" for t in ("dusk", "summer", "winter")]


def test_a_fitted_loop_closure_adapter_never_learns_from_a_sequence_it_closes_loops_on(tmp_path):
    with registered_colour_pca(tmp_path / "site"):
        path = tmp_path / "mini.yaml"
        loops = {"sequences": [["summer"], ["winter", "dusk"]], "adapters": ["colourpca"]}
        path.write_text(yaml.safe_dump({**BENCHMARK, "loop_closure": loops}))
        with pytest.raises(InputError, match=re.escape(
                f"{path}: training traversal 'dusk' is in loop_closure sequence(s) winter+dusk, which the fitted "
                "loop_closure adapter(s) colourpca are evaluated on")):
            load_benchmark(path)
        path.write_text(yaml.safe_dump({**{k: v for k, v in BENCHMARK.items() if k != "training"},
                                        "adapters": ["sad"], "examples": {"adapters": ["sad"]}}))
        with pytest.raises(InputError, match=re.escape(f"{path}: adapter(s) colourpca must be fitted")):
            load_benchmark(path)
        # the same sequence closed by SAD, which learns nothing, is fine
        path.write_text(yaml.safe_dump({**BENCHMARK, "loop_closure": {**loops, "adapters": ["sad"]}}))
        assert load_benchmark(path).loop_sequences() == {"summer": ["summer"], "winter+dusk": ["winter", "dusk"]}


def test_the_fit_job_of_netvlad_triplet_is_given_the_training_positions_and_records_them(embedded_mini_dataset,
                                                                                         tmp_path):
    benchmark = {**MINI_BENCHMARK, "adapters": ["sad", "netvlad-triplet"], "training": {"traversals": ["dusk"]}}
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=4096, benchmark=benchmark)
    result = snakemake(root, "-p", "results/models/mini/dusk/netvlad-triplet")
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert executed_outputs(output, "fit") == ["results/models/mini/dusk/netvlad-triplet"]
    assert executed_outputs(output, "positions") == ["results/positions/mini/dusk/1fps.parquet"]
    commands = [line for line in output.splitlines() if " fit netvlad-triplet " in line]
    assert len(commands) == 1 and "--places benchmarks/mini.yaml --positions results/positions/mini/dusk/1fps.parquet" \
        in commands[0], commands

    # what supervised the fit, from the positions table: planar metres, pairs within 15 m and beyond 25 m
    positions = root / "results" / "positions" / "mini" / "dusk" / "1fps.parquet"
    frame = pd.read_parquet(positions)
    placed = frame.dropna(subset=["lat_deg", "lon_deg"])
    xy = np.column_stack(local_xy(frame["lat_deg"].to_numpy(), frame["lon_deg"].to_numpy(),
                                  origin_deg=(placed["lat_deg"].iloc[0], placed["lon_deg"].iloc[0])))
    distances = cdist(xy, xy)
    np.fill_diagonal(distances, np.inf)
    queries = int(np.sum((distances <= 15).any(axis=1) & (np.where(np.isinf(distances), 0, distances) > 25).any(axis=1)))
    assert 0 < queries < len(frame)
    record = json.loads((root / "results" / "models" / "mini" / "dusk" / "netvlad-triplet" / "model.json").read_text())
    assert record["training"][0]["frames"] == "results/frames/mini/dusk/1fps-src224-224-rgb.parquet"
    assert record["places"] == {
        "definition": "benchmarks/mini.yaml", "ground_truth": {"kind": "position", "radius_m": 15, "max_gap_s": 3},
        "from": [{"positions": "results/positions/mini/dusk/1fps.parquet",
                  "sha256": hashlib.sha256(positions.read_bytes()).hexdigest()}],
        "unit": "m", "positive_within": 15.0, "negative_beyond": 25.0, "n_frames": len(frame),
        "n_placed": len(placed), "triplets": queries}
