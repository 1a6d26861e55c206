"""VLAD (algorithms/vlad.py): its parts against values worked out by hand from the definitions,
the contract kit, a byte-identical refit, and real Gardens Point frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_bow import significant_top1

from placebench.adapters.testing import training_images
from placebench.algorithms.vlad import VLAD, kmeans, principal_components, root_sift, vlad_vector

#: A two-word codebook in two dimensions.
CODEBOOK = np.array([[0.0, 0.0], [4.0, 0.0]], np.float32)


def test_vlad_of_two_descriptors_on_paper():
    # x1 = (1, 1): squared distances 2 and 10, word 0, residual (1, 1);
    # x2 = (3, -4): 25 and 17, word 1, residual (-1, -4).
    # intra-normalised: (1, 1)/sqrt 2 and (-1, -4)/sqrt 17; signed square roots:
    # 2^-1/4 (1, 1) and -(1/sqrt 17)^1/2, -(4/sqrt 17)^1/2; their squares sum to sqrt 2 + 5/sqrt 17.
    found = vlad_vector(np.array([[1, 1], [3, -4]], np.float32), CODEBOOK)
    s17 = math.sqrt(17)
    expected = np.array([2 ** -0.25, 2 ** -0.25, -(1 / s17) ** 0.5, -(4 / s17) ** 0.5])
    expected /= math.sqrt(math.sqrt(2) + 5 / s17)
    np.testing.assert_allclose(found, expected, rtol=1e-6)
    assert found.dtype == np.float32


def test_vlad_sums_the_residuals_of_a_word():
    # x3 = (1, -1) also goes to word 0 (2 vs 10): its residual sum (2, 0) intra-normalises to (1, 0)
    found = vlad_vector(np.array([[1, 1], [3, -4], [1, -1]], np.float32), CODEBOOK)
    s17 = math.sqrt(17)
    expected = np.array([1.0, 0.0, -(1 / s17) ** 0.5, -(4 / s17) ** 0.5]) / math.sqrt(1 + 5 / s17)
    np.testing.assert_allclose(found, expected, rtol=1e-6, atol=1e-7)


def test_without_intra_normalisation_and_power_law_vlad_is_the_l2_normalised_residuals():
    found = vlad_vector(np.array([[1, 1], [3, -4]], np.float32), CODEBOOK, intra_normalise=False, power=1.0)
    np.testing.assert_allclose(found, np.array([1, 1, -1, -4]) / math.sqrt(19), rtol=1e-6)


def test_an_image_without_descriptors_has_the_zero_vlad():
    found = vlad_vector(np.zeros((0, 2), np.float32), CODEBOOK)
    np.testing.assert_array_equal(found, np.zeros(4))


def test_root_sift_is_the_square_root_of_the_l1_normalised_descriptor():
    sift = np.zeros((1, 128), np.float32)
    sift[0, :3] = [4, 0, 12]  # L1: 1/4, 0, 3/4
    found = root_sift(sift)
    np.testing.assert_allclose(found[0, :3], [0.5, 0.0, math.sqrt(3) / 2], rtol=1e-6)
    assert not found[0, 3:].any() and np.linalg.norm(found) == pytest.approx(1.0)


def test_kmeans_finds_the_means_of_two_clear_clusters():
    points = np.array([[0, 0], [0, 2], [10, 10], [10, 12], [0, 1]], np.float32)
    centres = kmeans(points, 2, iterations=10, rng=np.random.default_rng(0))
    centres = centres[np.argsort(centres[:, 0])]
    np.testing.assert_allclose(centres, [[0, 1], [10, 11]], atol=1e-6)


def test_principal_components_of_points_on_a_line():
    # points along (1, 1, 0) about the mean (1, 2, 3): the first component is (1, 1, 0)/sqrt 2,
    # signed so that its largest entry (the first of two equal ones) is positive
    along = np.array([-2.0, -1.0, 1.0, 2.0])[:, None] * np.array([-1.0, -1.0, 0.0])
    offsets = np.array([[0, 0, 0.1], [0, 0, -0.1], [0, 0, -0.1], [0, 0, 0.1]])
    mean, components = principal_components(along + offsets + [1, 2, 3], 1)
    np.testing.assert_allclose(mean, [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(components, [[1 / math.sqrt(2), 1 / math.sqrt(2), 0]], atol=1e-12)


@pytest.fixture(scope="module")
def training() -> np.ndarray:
    return training_images(height=360, width=640)


def test_two_fits_give_byte_identical_models_with_pca_too(training):
    models = []
    for _ in range(2):
        adapter = VLAD(clusters=16, pca_dim=8, max_training_descriptors=20_000)
        adapter.fit(training)
        models.append(adapter.fitted_model())
    assert sorted(models[0]) == ["centres", "pca_components", "pca_mean"]
    assert models[0]["centres"].shape == (16, 128) and models[0]["pca_components"].shape == (8, 2048)
    for name in models[0]:
        assert models[0][name].dtype == models[1][name].dtype
        assert models[0][name].tobytes() == models[1][name].tobytes(), name
    rows = adapter.describe(training[:3])
    assert rows.shape == (3, 8) and np.allclose(np.linalg.norm(rows, axis=1), 1, atol=1e-5)


def test_a_textureless_image_has_the_zero_row_and_describe_before_fit_is_refused(training):
    with pytest.raises(RuntimeError, match="must be fitted"):
        VLAD().describe(training[:1])
    adapter = VLAD(clusters=16, max_training_descriptors=20_000, iterations=5)
    adapter.fit(training[:6])
    rows = adapter.describe(np.stack([np.full((360, 640), 90, np.uint8), training[0]]))
    assert rows.shape == (2, 16 * 128) and rows.dtype == np.float32 and np.isfinite(rows).all()
    assert not rows[0].any() and np.linalg.norm(rows[1]) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(adapter.compare(rows, rows, n_db=2), [[0, 1], [1, 0]], atol=1e-5)
    with pytest.raises(ValueError, match=r"codebook must have shape \(64, 128\)"):
        VLAD().load_model(adapter.fitted_model())


def test_a_pca_needs_more_training_images_than_dimensions(training):
    with pytest.raises(ValueError, match="PCA to 128 dimensions needs more than 128 training images, got 24"):
        VLAD(clusters=16, pca_dim=128, max_training_descriptors=20_000).fit(training)


def test_on_gardens_point_left_and_right_by_day_match_better_than_chance(shared_dir):
    from placebench.data.images import read_image_folder

    root = shared_dir / "data" / "gardens-point-walking"
    frames = {name: read_image_folder(root / name, size=(640, 360)).images
              for name in ("day_left", "day_right", "night_right")}
    adapter = VLAD()
    adapter.fit(frames["day_left"])
    left, right, night = (adapter.describe(frames[n]) for n in ("day_left", "day_right", "night_right"))
    assert left.shape == (200, 64 * 128) and np.isfinite(left).all()
    fraction, significant = significant_top1(adapter.compare(left, right, n_db=200))
    assert significant, f"day_left -> day_right: only {fraction:.1%} of top-1 matches within 2 frames"
    night_distances = adapter.compare(right, night, n_db=200)
    assert night_distances.shape == (200, 200) and np.all((night_distances >= 0) & (night_distances <= 4 + 1e-5))


@pytest.mark.parametrize("grid_step", [8, 0], ids=["dense", "detected"])
def test_the_descriptors_do_not_depend_on_opencv_threads(training, grid_step):
    import cv2

    adapter = VLAD(clusters=16, grid_step=grid_step, max_training_descriptors=20_000, iterations=5)
    previous = cv2.getNumThreads()
    try:
        runs = []
        for threads in (1, 2):
            cv2.setNumThreads(threads)
            adapter.fit(training[:6])
            runs.append((adapter.fitted_model()["centres"], adapter.describe(training[6:9])))
    finally:
        cv2.setNumThreads(previous)
    assert runs[0][0].tobytes() == runs[1][0].tobytes() and runs[0][1].tobytes() == runs[1][1].tobytes()
