"""The seqslam adapter, its variants and improvements, and seq(<adapter>) over any distance adapter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from placebench.adapters import DistanceAdapter, Matches
from placebench.adapters.registry import make_adapter, output_name
from placebench.adapters.seqslam import difference_matrix, enhance_contrast, patch_normalise, reference, sequence_search
from placebench.adapters.sequence import SequenceMatcher, SequenceParams
from placebench.algorithms.sad import SAD
from placebench.algorithms.seqslam import SeqSLAM, SeqSLAMParams

REQUIRED_VARIANTS = {
    "seqslam": {},
    "seqslam-no-contrast": {"contrast_enhancement": False},
    "seqslam-no-patchnorm": {"patch_normalisation": False},
    "seqslam-ds2": {"ds": 2},
    "seqslam-ds5": {"ds": 5},
    "seqslam-ds20": {"ds": 20},
    "seqslam-ds30": {"ds": 30},
    "seqslam-ds40": {"ds": 40},
    "seqslam-flat127": {"flat_tiles_to_127": True},
    "seqslam-velcorr": {"velocity_corrected_match": True},
}


def traversal(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random 'route' of 64x32 frames and a noisy, darker revisit of it."""
    rng = np.random.default_rng(seed)
    world = rng.integers(0, 256, (32, 64 + 2 * count), dtype=np.uint8)
    db = np.stack([world[:, 2 * i : 2 * i + 64] for i in range(count)])
    noise = rng.integers(-20, 21, db.shape)
    query = np.clip(db.astype(int) * 0.7 + noise, 0, 255).astype(np.uint8)
    return db, query


def test_defaults_are_the_originals():
    p = SeqSLAMParams()
    assert (p.patch_size, p.R, p.ds, p.vmin, p.vmax, p.Rwindow) == (8, 10, 10, 0.8, 1.2, 10)
    assert p.contrast_enhancement and p.patch_normalisation
    assert not p.flat_tiles_to_127 and not p.velocity_corrected_match
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.ds = 4


@pytest.mark.parametrize("variant, overrides", REQUIRED_VARIANTS.items())
def test_named_variants(variant, overrides):
    adapter = make_adapter(variant)
    assert isinstance(adapter, SeqSLAM)
    assert adapter.params == dataclasses.replace(SeqSLAMParams(), **overrides)
    assert output_name(variant) == variant


def test_default_variant_equals_the_reference_pipeline():
    db, query = traversal(60, 1)
    matches = make_adapter("seqslam").match(db, query)
    dd = reference.enhance_contrast(
        reference.difference_matrix(reference.patch_normalise(db), reference.patch_normalise(query))
    )
    index, ratio = reference.sequence_search(dd)
    np.testing.assert_array_equal(matches.matched_db_index, index)
    assert np.array_equal(matches.score, ratio, equal_nan=True)
    # The route is found: most matched queries point at their own frame (within one).
    matched = matches.matched_db_index >= 0
    assert np.mean(np.abs(matches.matched_db_index[matched] - np.flatnonzero(matched)) <= 1) > 0.9
    assert np.all(matches.matched_db_index[:5] == -1) and np.all(np.isnan(matches.score[-5:]))


def test_ablations_skip_their_stage():
    db, query = traversal(50, 2)
    no_contrast = make_adapter("seqslam-no-contrast").match(db, query)
    d = difference_matrix(patch_normalise(db), patch_normalise(query), divisor=len(db))
    expected = sequence_search(d)
    np.testing.assert_array_equal(no_contrast.matched_db_index, expected.matched_db_index)
    np.testing.assert_array_equal(no_contrast.score, expected.score)

    no_patchnorm = make_adapter("seqslam-no-patchnorm").match(db, query)
    expected = sequence_search(enhance_contrast(difference_matrix(db, query, divisor=len(db))))
    np.testing.assert_array_equal(no_patchnorm.matched_db_index, expected.matched_db_index)
    assert np.array_equal(no_patchnorm.score, expected.score, equal_nan=True)


def test_flat_tiles_to_127_changes_only_flat_tiles():
    rng = np.random.default_rng(3)
    images = rng.integers(0, 256, (4, 32, 64), dtype=np.uint8)
    images[:, :8, :8] = 77
    original = patch_normalise(images)
    improved = patch_normalise(images, flat_to_127=True)
    assert np.all(original[:, :8, :8] == 0) and np.all(improved[:, :8, :8] == 127)
    np.testing.assert_array_equal(original[:, 8:, :], improved[:, 8:, :])
    np.testing.assert_array_equal(original[:, :, 8:], improved[:, :, 8:])


def test_velocity_corrected_match_follows_the_trajectory():
    # The query runs at 1.2 database frames per query frame: the original reports start + 5,
    # the corrected match the frame the best trajectory visits at the query (start + 6 at v = 1.2).
    n, m = 80, 40
    truth = np.floor(np.arange(m) * 1.2).astype(int) + 10
    dd = np.full((n, m), 10.0, np.float32)
    dd[truth, np.arange(m)] = 0.0
    original = sequence_search(dd)
    corrected = sequence_search(dd, velocity_corrected=True)
    queries = np.arange(10, 30)
    shift = corrected.matched_db_index[queries] - original.matched_db_index[queries]
    assert set(shift) <= {0, 1} and shift.mean() > 0.5
    corrected_error = np.abs(corrected.matched_db_index[queries] - truth[queries])
    original_error = np.abs(original.matched_db_index[queries] - truth[queries])
    assert corrected_error.max() <= 1 and corrected_error.mean() < original_error.mean()
    np.testing.assert_array_equal(original.score, corrected.score)


def test_odd_ds_variant_warns_and_uses_the_next_even():
    db, query = traversal(40, 4)
    with pytest.warns(UserWarning, match="ds = 5 is odd"):
        ds5 = make_adapter("seqslam-ds5").match(db, query)
    ds6 = SeqSLAM(ds=6).match(db, query)
    np.testing.assert_array_equal(ds5.matched_db_index, ds6.matched_db_index)


@pytest.mark.parametrize("bad", [{"ds": 0}, {"vmin": 1.5}, {"R": 3}, {"Rwindow": -2}, {"patch_size": 0}])
def test_invalid_parameters_are_rejected_before_work(bad):
    db, query = traversal(20, 5)
    with pytest.raises(ValueError):
        SeqSLAM(**bad).match(db, query)


def test_seq_wraps_any_distance_adapter():
    adapter = make_adapter("seq(sad)")
    assert isinstance(adapter, SequenceMatcher) and isinstance(adapter.inner, SAD)
    assert adapter.name == "seq(sad)" and output_name("seq(sad)") == "seq-sad"
    assert adapter.params == SequenceParams()
    db, query = traversal(60, 6)
    matches = adapter.match(db, query)
    sad = SAD()
    expected = sequence_search(enhance_contrast(sad.compare(sad.describe(db), sad.describe(query), n_db=len(db))))
    np.testing.assert_array_equal(matches.matched_db_index, expected.matched_db_index)
    assert np.array_equal(matches.score, expected.score, equal_nan=True)
    assert adapter.parameters()["inner"] == "sad"


class NegatedCorrelation(DistanceAdapter):
    """A distance adapter defined here, to show seq(...) needs nothing but distance_matrix."""

    name = "test-negcorr"
    label = "negated correlation"

    @dataclasses.dataclass(frozen=True)
    class Params:
        pass

    variants = {"test-negcorr": {}}

    def distance_matrix(self, db, query):
        a = db.reshape(len(db), -1).astype(np.float64)
        b = query.reshape(len(query), -1).astype(np.float64)
        a = (a - a.mean(1, keepdims=True)) / a.std(1, keepdims=True)
        b = (b - b.mean(1, keepdims=True)) / b.std(1, keepdims=True)
        return (-(a @ b.T) / a.shape[1]).astype(np.float32)


def test_seq_over_a_new_adapter_with_its_own_parameters():
    db, query = traversal(60, 7)
    matcher = SequenceMatcher(NegatedCorrelation(), SequenceParams(ds=6, Rwindow=6))
    assert matcher.name == "seq(test-negcorr)"
    matches = matcher.match(db, query)
    assert isinstance(matches, Matches) and len(matches) == len(query)
    assert np.all(matches.matched_db_index[:3] == -1) and np.all(matches.matched_db_index[3:-3] >= 0)
    with pytest.raises(TypeError):
        SequenceMatcher(SeqSLAM())


def test_match_without_a_finite_alternative_is_not_the_most_confident():
    # 12 database rows, ds 10, Rwindow 10: only starts 0..3 stay inside the database (3 + 0.8 * 10
    # = 11), and every start more than 5 from the best is past it and scores +inf; the original's
    # ratio best / inf = 0 would rank this match above every other. It keeps its match and gets
    # the least confident ratio, 1.
    rng = np.random.default_rng(5)
    dd = rng.uniform(0.1, 1.0, (12, 11)).astype(np.float32)
    found = sequence_search(dd)
    assert found.matched_db_index[5] >= 0
    assert found.score[5] == 1.0
    index, ratio = reference.sequence_search(dd)
    assert index[5] == found.matched_db_index[5] and ratio[5] == 1.0
    # with a finite alternative (a longer database) the ratio is best / second, below 1
    longer = sequence_search(rng.uniform(0.1, 1.0, (40, 11)).astype(np.float32))
    assert 0 < longer.score[5] < 1
