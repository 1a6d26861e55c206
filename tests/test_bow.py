"""The binary bag of words (algorithms/bow.py): its parts against values worked out by hand from
DBoW2's definitions, the contract kit, a deterministic fit, and real Gardens Point frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placebench.adapters.testing import training_images
from placebench.algorithms.bow import (
    BoW,
    VocabularyTree,
    bow_vector,
    hamming,
    inverse_document_frequency,
    k_majority,
    l1_distances,
    majority,
)


def words_of(*first_bytes: int) -> np.ndarray:
    """256-bit words, uint8 (n, 32), whose first byte is given and whose other bytes are 0."""
    words = np.zeros((len(first_bytes), 32), np.uint8)
    words[:, 0] = first_bytes
    return words


def test_hamming_distance_counts_the_differing_bits():
    a = words_of(0b11110000, 0b00000000)
    b = words_of(0b11110000, 0b10000001, 0b11111111)
    b[2, 31] = 0b00000111  # three more bits, in the last byte
    expected = np.array([[0, 4, 4 + 3],
                         [4, 2, 8 + 3]])
    np.testing.assert_array_equal(hamming(a, b), expected)


def test_the_centre_of_three_words_is_their_bitwise_majority():
    # bits 7..0: 11110000, 11001100, 10101010 -> set where two of three have it: 11101000
    centre = majority(words_of(0b11110000, 0b11001100, 0b10101010))
    np.testing.assert_array_equal(centre, words_of(0b11101000)[0])


def test_a_bit_held_by_exactly_half_of_the_words_is_set_as_in_dbow2():
    np.testing.assert_array_equal(majority(words_of(0b11110000, 0b00001111)), words_of(0b11111111)[0])


def test_k_majority_separates_clusters_of_words_and_gives_their_majorities():
    # two clusters: around 0x00 (0x00, 0x01, 0x02) and around 0xFF (0xFF, 0xFE, 0xFD)
    words = words_of(0x00, 0xFF, 0x01, 0xFE, 0x02, 0xFD)
    centres, labels = k_majority(words, 2, iterations=10, rng=np.random.default_rng(0))
    assert len(centres) == 2
    assert labels[0] == labels[2] == labels[4] != labels[1] == labels[3] == labels[5]
    # majorities by hand: 0x00,0x01,0x02 -> 0x00; 0xFF,0xFE,0xFD -> 0xFF (bit 0: 1,0,1; bit 1: 1,1,0)
    np.testing.assert_array_equal(centres[labels[0]], words_of(0x00)[0])
    np.testing.assert_array_equal(centres[labels[1]], words_of(0xFF)[0])


def test_fewer_distinct_words_than_branches_become_the_centres_themselves():
    words = words_of(0x0F, 0xF0, 0x0F)
    centres, labels = k_majority(words, 4, iterations=10, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(centres, words_of(0x0F, 0xF0))
    np.testing.assert_array_equal(labels, [0, 1, 0])


def test_a_learned_tree_gives_each_group_of_words_a_leaf_of_its_own():
    # noisy copies of four base words in two pairs: A and A' (16 bits apart), B = not A and B'
    rng = np.random.default_rng(3)
    a = rng.integers(0, 256, size=32, dtype=np.uint8)
    bases = np.stack([a, a, ~a, ~a])
    bases[[1, 3], :2] ^= 0xFF
    groups = np.repeat(np.arange(4), 30)
    words = bases[groups].copy()
    flips = rng.integers(0, 256, size=len(words))  # flip one bit of each copy
    words[np.arange(len(words)), flips // 8] ^= (1 << (flips % 8)).astype(np.uint8)
    tree = VocabularyTree.learn(words, branching=2, depth=2, iterations=10, rng=np.random.default_rng(0))
    leaves = tree.leaves(words)
    per_group = [set(leaves[groups == g]) for g in range(4)]
    assert all(len(s) == 1 for s in per_group), per_group
    assert len(set.union(*per_group)) == 4
    assert tree.words == 4 and set(leaves) <= set(range(4))


def test_a_word_goes_down_to_the_nearest_child_at_each_level():
    # branching 2, depth 2, built by hand: level 1 = [0x00.., 0xFF..]; children of node 0 are
    # [0x00, 0x0F], of node 1 [0xF0, 0xFF]; leaf 1 is the second child of the first node.
    centres = np.concatenate([words_of(0x00, 0xFF), words_of(0x00, 0x0F, 0xF0, 0xFF)])
    centres[[1, 4, 5], 1:] = 0xFF  # the 0xFF.. side: every other byte set too
    tree = VocabularyTree(centres, np.ones(6, bool), branching=2, depth=2)
    query = words_of(0x07, 0xE0)
    query[1, 1:] = 0xFF
    # 0x07 (3 bits): level 1 -> 0x00.. (3 vs 253); level 2: 0x00 (3) vs 0x0F (1) -> leaf 1
    # 0xE0..FF: level 1 -> 0xFF.. (5 vs 251); level 2: 0xF0.. (1) vs 0xFF.. (5) -> leaf 2
    np.testing.assert_array_equal(tree.leaves(query), [1, 2])
    valid = np.ones(6, bool)
    valid[3] = False  # without leaf 1, 0x07 goes to leaf 0
    np.testing.assert_array_equal(VocabularyTree(centres, valid, branching=2, depth=2).leaves(query), [0, 2])


def test_tf_idf_of_a_tiny_example_by_hand():
    # four training images' words; word 0 is in images 1 and 3, word 1 in 1 and 2, words 2, 3 in one each
    training = [np.array([0, 0, 1]), np.array([1, 2]), np.array([0]), np.array([3])]
    idf = inverse_document_frequency(training, 5)
    np.testing.assert_allclose(idf, [math.log(2), math.log(2), math.log(4), math.log(4), 0.0])
    # an image with words [0, 0, 2]: counts (2, 0, 1) weighted (2 log 2, 0, log 4 = 2 log 2), L1 -> 1/2, 0, 1/2
    np.testing.assert_allclose(bow_vector(np.array([0, 0, 2]), idf), [0.5, 0, 0.5, 0, 0], rtol=1e-6)
    # a word every training image holds weighs nothing
    assert inverse_document_frequency([np.array([0]), np.array([0, 1])], 2)[0] == 0.0
    assert not bow_vector(np.array([4, 4]), idf).any()


def test_the_l1_distance_of_normalised_histograms_and_of_empty_ones():
    a = np.array([[0.5, 0, 0.5, 0], [0, 0, 0, 0]], np.float32)
    b = np.array([[0, 0.5, 0.5, 0], [0.5, 0, 0.5, 0], [0, 0, 0, 0], [0, 0, 0, 1]], np.float32)
    # |a0 - b0|_1 = 0.5 + 0.5 = 1; a0 = b1; disjoint words: 2; the empty vector is at 2 from all
    expected = np.array([[1, 0, 2, 2], [2, 2, 2, 2]], np.float32)
    found = l1_distances(a, b, chunk_elements=4)  # a few query rows at a time
    np.testing.assert_allclose(found, expected, atol=1e-6)
    assert found.dtype == np.float32 and found.shape == (2, 4)


@pytest.fixture(scope="module")
def fitted() -> BoW:
    adapter = BoW()
    adapter.fit(training_images(height=360, width=640))
    return adapter


def test_a_textureless_image_is_described_as_zeros_at_the_largest_distance(fitted):
    images = np.stack([np.full((360, 640), 128, np.uint8), training_images(height=360, width=640, n=1)[0]])
    rows = fitted.describe(images)
    assert rows.shape == (2, 1000) and rows.dtype == np.float32 and np.isfinite(rows).all()
    assert not rows[0].any() and rows[1].sum() == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(fitted.compare(rows, rows, n_db=2), [[2, 2], [2, 0]], atol=1e-5)


def test_describe_before_fit_is_refused_and_a_model_of_another_shape_too(fitted):
    with pytest.raises(RuntimeError, match="must be fitted"):
        BoW().describe(np.zeros((1, 360, 640), np.uint8))
    with pytest.raises(ValueError, match="branching 10 and depth 2 has 110 nodes"):
        BoW(depth=2).load_model(fitted.fitted_model())


def test_two_fits_give_byte_identical_models_and_another_seed_another(fitted):
    images = training_images(height=360, width=640)
    again = BoW()
    again.fit(images)
    first, second = fitted.fitted_model(), again.fitted_model()
    assert sorted(first) == ["centres", "idf", "valid"]
    assert all(first[k].tobytes() == second[k].tobytes() and first[k].dtype == second[k].dtype for k in first)
    other = BoW(seed=1)
    other.fit(images)
    assert other.fitted_model()["centres"].tobytes() != first["centres"].tobytes()


def significant_top1(distances: np.ndarray, *, tolerance: int = 2, p_value: float = 1e-6) -> tuple[float, bool]:
    """(fraction of queries whose nearest database image is within ``tolerance`` frames, and whether
    that many is more than chance: the probability of at least as many under uniformly random
    matches, binomial, is below ``p_value``)."""
    from scipy.stats import binom

    n_db, n_query = distances.shape
    correct = int(np.sum(np.abs(distances.argmin(axis=0) - np.arange(n_query)) <= tolerance))
    chance = (2 * tolerance + 1) / n_db
    return correct / n_query, bool(binom.sf(correct - 1, n_query, chance) < p_value)


@pytest.fixture(scope="module")
def gardens_point(shared_dir):
    from placebench.data.images import read_image_folder

    root = shared_dir / "data" / "gardens-point-walking"
    return {name: read_image_folder(root / name, size=(640, 360)).images
            for name in ("day_left", "day_right", "night_right")}


def test_on_gardens_point_left_and_right_by_day_match_better_than_chance(gardens_point):
    adapter = BoW()
    adapter.fit(gardens_point["day_left"])
    left, right, night = (adapter.describe(gardens_point[n]) for n in ("day_left", "day_right", "night_right"))
    assert left.shape == (200, 1000) and np.isfinite(left).all()
    fraction, significant = significant_top1(adapter.compare(left, right, n_db=200))
    assert significant, f"day_left -> day_right: only {fraction:.1%} of top-1 matches within 2 frames"
    night_distances = adapter.compare(right, night, n_db=200)
    assert night_distances.shape == (200, 200) and np.all((night_distances >= 0) & (night_distances <= 2))


def test_the_words_do_not_depend_on_opencv_threads(fitted):
    import cv2

    images = training_images(height=360, width=640, n=3)
    previous = cv2.getNumThreads()
    try:
        described = []
        for threads in (1, 2):
            cv2.setNumThreads(threads)
            described.append(fitted.describe(images))
    finally:
        cv2.setNumThreads(previous)
    assert described[0].tobytes() == described[1].tobytes()
