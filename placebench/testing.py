"""The adapter contract kit: checks that any adapter, ours or a third party's, honours the interface.

Use it from a test suite::

    from placebench.testing import check_adapter
    def test_my_adapter():
        check_adapter(MyAdapter)

Each check raises ``AssertionError`` with a message saying what is wrong.
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np

from placebench.adapters import DistanceAdapter, Matcher, Matches
from placebench.validation import ContractViolation, check_distance_matrix
from placebench.validation import check_matches as check_matches_form

SIZES = ((32, 64), (32, 48))


def synthetic_route(n: int, *, height: int = 32, width: int = 64, seed: int = 0) -> np.ndarray:
    """A smooth random "route": n distinct, slowly changing grey images, uint8 (n, height, width)."""
    rng = np.random.default_rng(seed)
    strip = rng.integers(0, 256, size=(height, width + 4 * n), dtype=np.int64)
    strip = (strip + np.roll(strip, 1, axis=1) + np.roll(strip, 1, axis=0)) // 3
    return np.stack([strip[:, 4 * i: 4 * i + width] for i in range(n)]).astype(np.uint8)


def check_class(cls: type[Matcher]) -> None:
    """Static parts of the contract: name, label, parameters and variants."""
    assert issubclass(cls, Matcher), f"{cls.__name__} must derive from placebench.adapters.Matcher"
    assert not inspect.isabstract(cls), f"{cls.__name__} leaves abstract methods unimplemented"
    assert isinstance(cls.name, str) and cls.name, f"{cls.__name__}.name must be a non-empty string"
    assert isinstance(cls.label, str) and cls.label, f"{cls.__name__}.label must be a non-empty string"
    assert dataclasses.is_dataclass(cls.Params), f"{cls.__name__}.Params must be a dataclass"
    assert cls.Params.__dataclass_params__.frozen, f"{cls.__name__}.Params must be frozen"
    assert cls.name in cls.variants, f"{cls.__name__}.variants must contain the default variant {cls.name!r}"
    assert cls.variants[cls.name] == {}, f"variant {cls.name!r} must use the defaults"
    fields = {f.name for f in dataclasses.fields(cls.Params)}
    for variant, overrides in cls.variants.items():
        unknown = set(overrides) - fields
        assert not unknown, f"variant {variant!r} sets unknown parameters {sorted(unknown)}"


def check_matches(adapter: Matcher, db: np.ndarray, query: np.ndarray) -> Matches:
    """Run ``adapter`` once and check its output's form; return the matches.

    The form is checked before anything else: a distance adapter's matrix (shape, floating
    dtype, finite entries), then the matches (type, length, int64 indices in range, a finite
    score for every matched query), then that the input images were left unchanged.
    """
    db_copy, query_copy = db.copy(), query.copy()
    if isinstance(adapter, DistanceAdapter):
        try:
            distances = check_distance_matrix(adapter.distance_matrix(db, query), n_db=len(db), n_query=len(query))
        except ContractViolation as exc:
            raise AssertionError(str(exc)) from None
        assert distances.dtype == np.float32, f"distance matrix must be float32, got {distances.dtype}"
        assert np.array_equal(db, db_copy) and np.array_equal(query, query_copy), "adapter modified its input images"
    try:
        found = adapter.match(db, query)
    except Exception as exc:  # the kit reports what went wrong, whatever the adapter raised
        raise AssertionError(f"match() raised {type(exc).__name__}: {exc}") from exc
    assert np.array_equal(db, db_copy) and np.array_equal(query, query_copy), "adapter modified its input images"
    try:
        check_matches_form(found, n_db=len(db), n_query=len(query))
    except ContractViolation as exc:
        raise AssertionError(str(exc)) from None
    return found


def contract_image_sets(*, n_db: int = 40, n_query: int = 33) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The (database, query, true database position of each query) sets :func:`check_adapter` runs
    on: at each of :data:`SIZES`, a smooth random route and a noisy stretch of it."""
    sets = []
    for height, width in SIZES:
        db = synthetic_route(n_db, height=height, width=width, seed=1)
        rng = np.random.default_rng(2)
        picks = np.arange(n_query) + (n_db - n_query) // 2
        noisy = db[picks].astype(np.int16) + rng.integers(-3, 4, size=db[picks].shape)
        sets.append((db, np.clip(noisy, 0, 255).astype(np.uint8), picks))
    return sets


def check_adapter(cls: type[Matcher], *, n_db: int = 40, n_query: int = 33, min_accuracy: float = 0.8) -> None:
    """The whole contract for the default variant of ``cls``.

    Checks the class, then on smooth random routes of 64x32 and 48x32 images with n_db != n_query:
    form of the output first (dtype, shape, finiteness, index range), no mutation of inputs,
    determinism, and that a query traversal made of a
    stretch of the database's own images with slight noise is matched to the right places: at least
    half of the queries matched, and at least ``min_accuracy`` of the matches right.
    """
    check_class(cls)
    adapter = cls()
    for db, query, picks in contract_image_sets(n_db=n_db, n_query=n_query):
        height, width = db.shape[1:]
        first = check_matches(adapter, db, query)
        second = check_matches(adapter, db, query)
        assert np.array_equal(first.matched_db_index, second.matched_db_index), "matches differ between two runs"
        assert np.array_equal(first.score, second.score, equal_nan=True), "scores differ between two runs"
        matched = first.matched_db_index >= 0
        assert matched.mean() >= 0.5, f"only {matched.mean():.2f} of the queries matched at {width}x{height}"
        accuracy = float(np.mean(first.matched_db_index[matched] == picks[matched]))
        assert accuracy >= min_accuracy, f"only {accuracy:.2f} of the matches right at {width}x{height}"
