"""Every registered adapter passes the contract kit; the kit catches broken adapters."""

from dataclasses import dataclass

import numpy as np
import pytest

from placebench.adapters import DistanceAdapter, Matches, Matcher
from placebench.registry import adapter_classes, make_adapter, output_name
from placebench.testing import check_adapter, check_class


@pytest.mark.parametrize("name", sorted(adapter_classes()))
def test_registered_adapter_honours_contract(name, tmp_path, monkeypatch):
    if name == "precomputed":  # descriptors made elsewhere: here, HOG's, stored for every image set
        from placebench.descriptors import write_descriptors
        from placebench.testing import contract_image_sets

        hog = make_adapter("hog")
        for db, query, _ in contract_image_sets():
            for images in (db, query):
                write_descriptors(hog.describe(images), tmp_path, images)
        monkeypatch.setenv("PLACEBENCH_DESCRIPTORS", str(tmp_path))
    if name == "precomputed-matches":  # matches made elsewhere: here, HOG's, written as placebench match does
        from placebench.cli import matches_csv
        from placebench.descriptors import matches_path
        from placebench.testing import contract_image_sets

        for db, query, _ in contract_image_sets():
            matches_path(tmp_path, db, query).write_text(matches_csv(make_adapter("hog").match(db, query)))
        monkeypatch.setenv("PLACEBENCH_MATCHES", str(tmp_path))
    check_adapter(adapter_classes()[name])


def test_builtin_adapters_are_registered():
    assert {"sad", "hog", "seqslam"} <= set(adapter_classes())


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
