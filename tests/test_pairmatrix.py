"""The distance matrix of a pair: mean-pooled blocks of the compare stage, and its bad inputs named."""

from __future__ import annotations

import numpy as np
import pytest

from placebench.adapters.registry import make_adapter
from placebench.errors import InputError
from placebench.reporting.pairmatrix import pair_matrix_figure, pool_edges, pooled_distances
from placebench.truth.groundtruth import by_frame_sync, write_ground_truth


def test_pool_edges_split_into_nearly_equal_runs():
    assert pool_edges(7, size=3).tolist() == [0, 2, 5, 7]  # 7 / 3 = 2.33: runs of 2, 3, 2
    assert pool_edges(4, size=400).tolist() == [0, 1, 2, 3, 4]  # fewer frames than cells: one cell each


@pytest.mark.parametrize("block_rows", [1, 2, 3, 2048])
def test_cells_are_the_means_of_their_runs_whatever_the_block(block_rows):
    # constant frames: SAD's distance between database frame i and query frame j grows with |10 i - 10 j|
    sad = make_adapter("sad")
    db = np.stack([np.full((32, 64), 10 * i, np.uint8) for i in range(7)])
    query = np.stack([np.full((32, 64), 10 * j, np.uint8) for j in range(5)])
    full = sad.compare(db, query, n_db=7).astype(np.float64)
    assert full[3, 1] > full[2, 1] > full[1, 1] == 0
    pooled = pooled_distances(sad, db, query, n_db=7, size=3, block_rows=block_rows)
    # rows 0-1 | 2-4 | 5-6 against columns 0-1 | 2 | 3-4
    assert pooled.shape == (3, 3)
    assert pooled[0, 0] == pytest.approx(full[0:2, 0:2].mean())
    assert pooled[1, 1] == pytest.approx(full[2:5, 2].mean())
    assert pooled[2, 2] == pytest.approx(full[5:7, 3:5].mean())
    assert pooled[2, 0] == pytest.approx(full[5:7, 0:2].mean())


def _table(path, images, index):
    from placebench.data.frametable import FrameTable, write_frame_table

    n = len(images)
    write_frame_table(FrameTable(images, np.asarray(index), np.arange(n, dtype=float), np.array(["x"] * n, dtype=object)),
                      path)
    return path


def test_a_picture_is_drawn_and_bad_inputs_are_named(tmp_path):
    from placebench.adapters.features import describe_frames

    images = np.random.default_rng(1).integers(0, 255, (6, 32, 64), dtype=np.uint8)
    traversal = _table(tmp_path / "summer.parquet", images, np.arange(6))
    db, query = _table(tmp_path / "db.parquet", images, np.arange(6)), _table(tmp_path / "query.parquet", images[:4],
                                                                             np.arange(4))
    features = tmp_path / "features"
    describe_frames("sad", traversal, out=features, windows=["full"])
    gt = tmp_path / "gt.parquet"
    write_ground_truth(by_frame_sync(np.arange(6), np.arange(4), tolerance_frames=0), gt)
    out = tmp_path / "matrix.png"
    pair_matrix_figure("sad", features, features, gt, frames=(db, query), out=out, title="a <b> title")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    wrong = tmp_path / "gt-wrong.parquet"
    write_ground_truth(by_frame_sync(np.arange(5), np.arange(4), tolerance_frames=0), wrong)
    with pytest.raises(InputError, match="ground truth of 5 x 4 frames, the features are 6 x 4") as raised:
        pair_matrix_figure("sad", features, features, wrong, frames=(db, query), out=tmp_path / "other.png", title="")
    assert str(wrong) in str(raised.value) and not (tmp_path / "other.png").exists()
    narrow = tmp_path / "narrow"
    from placebench.algorithms.sad import SAD

    original = SAD.min_size
    SAD.min_size = (65, 1)
    try:
        describe_frames("sad", traversal, out=narrow, windows=["full"])
    finally:
        SAD.min_size = original
    with pytest.raises(InputError, match="holds no features") as raised:
        pair_matrix_figure("sad", narrow, features, gt, frames=(db, query), out=tmp_path / "other.png", title="")
    assert str(narrow / "full.npy") in str(raised.value)
    (features / "full.npy").write_bytes(b"not a numpy file")
    with pytest.raises(InputError, match="not a features file"):
        pair_matrix_figure("sad", features, features, gt, frames=(db, query), out=tmp_path / "other.png", title="")


def test_pictures_are_listed_per_ranked_case_and_algorithm_that_can_match_the_frames():
    from dataclasses import replace
    from pathlib import Path

    from placebench.protocols.benchmark import load_benchmark
    from placebench.reporting.pairmatrix import pair_matrices

    bench = load_benchmark(Path(__file__).resolve().parents[1] / "benchmarks" / "embedded.yaml")
    listed = pair_matrices(bench, reports="reports")
    ranked = [case.pair for case in bench.cases() if case.protocol == bench.ranked_protocol()]
    # seqslam, sad, hog, bow, vlad, netvlad; seq(sad), seq(hog) and seq(netvlad) describe as sad, hog and
    # netvlad; BoW and VLAD see their own input (at least 320 pixels wide), not the 64x32 frames
    assert sorted({m["describer"] for m in listed}) == ["bow", "hog", "netvlad", "sad", "seqslam", "vlad"]
    assert sorted(m["pair"] for m in listed) == sorted(ranked * 6)
    assert listed[0]["path"] == f"reports/embedded/matrices/{listed[0]['protocol']}/{listed[0]['pair']}/{listed[0]['describer']}.png"
    # frames smaller than HOG's least size: HOG gets no picture
    hog = make_adapter("hog")
    small = replace(bench, frames={**bench.frames, "width": hog.min_size[0] - 1})
    assert hog.cannot_match(hog.min_size[0] - 1, bench.frames["height"]) is not None
    assert "hog" not in {m["describer"] for m in pair_matrices(small, reports="reports")}
