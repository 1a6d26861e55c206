"""Every registered adapter passes the contract kit; the kit catches broken adapters."""

from dataclasses import dataclass

import numpy as np
import pytest

from placebench.adapters import DescriptorAdapter, DistanceAdapter, Matches, Matcher
from placebench.adapters.registry import adapter_classes, make_adapter, output_name
from placebench.adapters.testing import check_adapter, check_class, check_fit


@pytest.mark.parametrize("name", sorted(adapter_classes()))
def test_registered_adapter_honours_contract(name, tmp_path, monkeypatch):
    if name == "netvlad-triplet":
        # netvlad's describe, compare and search (checked whole in the netvlad case; ~20 s here): only
        # its own fit, given the kit's places, is checked again
        from placebench.algorithms.netvlad import NetVLAD

        cls = adapter_classes()[name]
        assert all(getattr(cls, stage) is getattr(NetVLAD, stage) for stage in ("describe", "compare", "search"))
        check_class(cls)
        check_fit(cls)
        return
    if name == "precomputed":  # descriptors made elsewhere: here, HOG's, stored for every image set
        from placebench.adapters.descriptors import write_descriptors
        from placebench.adapters.testing import contract_image_sets

        hog = make_adapter("hog")
        for db, query, _ in contract_image_sets():
            for images in (db, query):
                write_descriptors(hog.describe(images), tmp_path, images)
        monkeypatch.setenv("PLACEBENCH_DESCRIPTORS", str(tmp_path))
    if name == "precomputed-matches":  # matches made elsewhere: here, HOG's, written as placebench match does
        from placebench.adapters.descriptors import matches_path
        from placebench.adapters.testing import contract_image_sets
        from placebench.cli import matches_csv

        for db, query, _ in contract_image_sets():
            matches_path(tmp_path, db, query).write_text(matches_csv(make_adapter("hog").match(db, query)))
        monkeypatch.setenv("PLACEBENCH_MATCHES", str(tmp_path))
    check_adapter(adapter_classes()[name])


def test_builtin_adapters_are_registered():
    # the contract kit runs on each of them through test_registered_adapter_honours_contract
    assert {"sad", "hog", "seqslam", "bow", "vlad", "netvlad"} <= set(adapter_classes())


def test_seq_wrapper_names_and_contract():
    assert output_name("seq(hog)") == "seq-hog"
    wrapped = make_adapter("seq(hog)")
    assert wrapped.label.lower().startswith("seq(")
    db = np.random.default_rng(0).integers(0, 256, (30, 32, 64), dtype=np.uint8)
    found = wrapped.match(db, db)
    assert len(found) == 30


@dataclass(frozen=True)
class _P:
    pass


class _MutatingAdapter(DistanceAdapter):
    name = "mutating"
    label = "mutating"
    Params = _P
    variants = {"mutating": {}}

    def distance_matrix(self, db, query):
        db[...] = 0
        return np.zeros((len(db), len(query)), np.float32)


class _WrongLength(Matcher):
    name = "wronglength"
    label = "wrong"
    Params = _P
    variants = {"wronglength": {}}

    def match(self, db, query):
        return Matches(np.zeros(1, np.int64), np.zeros(1))


class _Reversed(DistanceAdapter):
    """Prefers the most different image: well-formed output, wrong matches."""

    name = "reversed"
    label = "reversed"
    Params = _P
    variants = {"reversed": {}}

    def distance_matrix(self, db, query):
        a = db.reshape(len(db), -1).astype(np.float32)
        b = query.reshape(len(query), -1).astype(np.float32)
        return -np.abs(a[:, None, :] - b[None, :, :]).sum(axis=2)


class _NegativeInfinity(_Reversed):
    """Right matches, but one -inf distance: the form is checked before the accuracy."""

    name = "neginf"
    variants = {"neginf": {}}

    def distance_matrix(self, db, query):
        d = -super().distance_matrix(db, query)
        d[0, 0] = -np.inf
        return d


class _Strings(DistanceAdapter):
    name = "strings"
    label = "strings"
    Params = _P
    variants = {"strings": {}}

    def distance_matrix(self, db, query):
        return np.full((len(db), len(query)), "near")


class _NaNScore(Matcher):
    name = "nanscore"
    label = "nanscore"
    Params = _P
    variants = {"nanscore": {}}

    def match(self, db, query):
        return Matches(np.arange(len(query), dtype=np.int64) % len(db), np.full(len(query), np.inf))


class _NoDefault(_WrongLength):
    name = "nodefault"
    variants = {"something": {}}


@pytest.mark.parametrize(
    "cls, message",
    [
        (_MutatingAdapter, "modified its input"),
        (_WrongLength, "matches for"),
        (_NoDefault, "default variant"),
        (_Reversed, "of the matches right"),
        (_NegativeInfinity, "non-finite distances"),
        (_Strings, "<U4 values, expected float32"),
        (_NaNScore, "matched queries must have a finite score"),
    ],
)
def test_kit_rejects_broken_adapters(cls, message):
    with pytest.raises(AssertionError, match=message):
        check_adapter(cls)


def test_kit_rejects_unfrozen_params():
    @dataclass
    class Loose:
        x: int = 1

    class LooseAdapter(_WrongLength):
        name = "loose"
        Params = Loose
        variants = {"loose": {}}

    with pytest.raises(AssertionError, match="frozen"):
        check_class(LooseAdapter)


# -- the stages of a descriptor adapter, each checked on its own ---------------------------------------


class _Pixels(DescriptorAdapter):
    """Raw pixels compared by L1: a correct descriptor adapter to break one stage at a time."""

    name = "pixels"
    label = "pixels"
    Params = _P
    variants = {"pixels": {}}

    def describe(self, images):
        return images.reshape(len(images), -1).astype(np.float32)

    def compare(self, db_features, query_features, *, n_db):
        return np.abs(db_features[:, None, :] - query_features[None, :, :]).sum(axis=2).astype(np.float32)


class _SetNormalised(_Pixels):
    """Features centred on the mean of the images described together: not per image."""

    name = "setnorm"
    variants = {"setnorm": {}}

    def describe(self, images):
        features = super().describe(images)
        return features - features.mean(axis=0)


class _WholeMatrixDivisor(_Pixels):
    """Divides by the rows it was given instead of the case's n_db: blocks differ from the whole."""

    name = "blockdivisor"
    variants = {"blockdivisor": {}}

    def compare(self, db_features, query_features, *, n_db):
        return super().compare(db_features, query_features, n_db=n_db) / np.float32(len(db_features))


class _RowsMissing(_Pixels):
    name = "rowsmissing"
    variants = {"rowsmissing": {}}

    def describe(self, images):
        return super().describe(images)[1:]


class _ObjectFeatures(_Pixels):
    name = "objectfeatures"
    variants = {"objectfeatures": {}}

    def describe(self, images):
        return np.array([str(i) for i in range(len(images))], dtype=object)


class _UnknownSearch(_Pixels):
    name = "unknownsearch"
    variants = {"unknownsearch": {}}
    search = "nearest"


class _FitsWithoutFit(_Pixels):
    name = "fitswithoutfit"
    variants = {"fitswithoutfit": {}}
    fits = True


@pytest.mark.parametrize(
    "cls, message",
    [
        (_SetNormalised, "describe is not per image"),
        (_WholeMatrixDivisor, "is not that block of the whole matrix"),
        (_RowsMissing, r"shape \(39, 2048\) for 40 images"),
        (_ObjectFeatures, "object values, expected an integer or floating dtype"),
        (_UnknownSearch, "must be NearestSearch"),
        (_FitsWithoutFit, "does not implement fit"),
    ],
)
def test_kit_checks_every_declared_stage(cls, message):
    with pytest.raises(AssertionError, match=message):
        check_adapter(cls)


class _Projected(_Pixels):
    """Fitted: the mean training image is subtracted, so describing needs fit() first."""

    name = "projected"
    variants = {"projected": {}}
    fits = True

    def fit(self, training_images):
        _Projected.trained_on = training_images.copy()
        self.mean = training_images.reshape(len(training_images), -1).astype(np.float32).mean(axis=0)

    def describe(self, images):
        return super().describe(images) - self.mean

    def fitted_model(self):
        return {"mean": self.mean}

    def load_model(self, model):
        self.mean = model["mean"]


class _DescribesUnfitted(_Projected):
    name = "describesunfitted"
    variants = {"describesunfitted": {}}
    mean = np.float32(0)


class _RandomFit(_Projected):
    name = "randomfit"
    variants = {"randomfit": {}}

    def fit(self, training_images):
        super().fit(training_images)
        self.mean = self.mean + np.random.default_rng().random(self.mean.shape, np.float32)


class _ForgetsModel(_Projected):
    name = "forgetsmodel"
    variants = {"forgetsmodel": {}}

    def load_model(self, model):
        self.mean = np.zeros_like(model["mean"])


@pytest.mark.parametrize(
    "cls, message",
    [
        (_DescribesUnfitted, r"describe\(\) ran before fit\(\)"),
        (_RandomFit, "fit\\(\\) is not deterministic"),
        (_ForgetsModel, "given the fitted model by load_model\\(\\) describes otherwise"),
    ],
)
def test_kit_checks_the_fit_stage(cls, message):
    with pytest.raises(AssertionError, match=message):
        check_adapter(cls)


def test_kit_fits_an_adapter_that_declares_fit_on_training_images_of_their_own():
    from placebench.adapters.testing import contract_image_sets

    check_adapter(_Projected)
    trained = _Projected.trained_on
    for db, query, _ in contract_image_sets():
        assert not any(np.array_equal(trained[:1], image[None]) for image in (*db, *query))


def test_a_fitted_adapter_is_refused_by_the_workflow_until_definitions_name_training_data(tmp_path):
    from placebench.adapters.features import describe_frames
    from placebench.adapters.registry import registry
    from placebench.adapters.testing import synthetic_route
    from placebench.adapters.validation import AdapterError
    from placebench.data.frametable import FrameTable, write_frame_table

    images = synthetic_route(5)
    write_frame_table(FrameTable(images, np.arange(5), np.arange(5.0), np.array(["x"] * 5, dtype=object)),
                      tmp_path / "db.parquet")
    registry().variants["projected"] = (_Projected, {})
    try:
        with pytest.raises(AdapterError, match="must be fitted on training images"):
            describe_frames("projected", tmp_path / "db.parquet", out=tmp_path / "f", windows=["full"])
    finally:
        del registry().variants["projected"]
    assert not (tmp_path / "f").exists()
