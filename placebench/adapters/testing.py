"""The adapter contract kit: checks that any adapter, ours or a third party's, honours the interface.

Use it from a test suite::

    from placebench.adapters.testing import check_adapter
    def test_my_adapter():
        check_adapter(MyAdapter)

Each check raises ``AssertionError`` with a message saying what is wrong. A
:class:`~placebench.adapters.DescriptorAdapter` has every stage it declares checked on its own
(:func:`check_stages`): fit (:func:`check_fit`: deterministic, inputs unchanged, describe refused
before it, its model restored by ``load_model``; an adapter whose fit needs places is given
:func:`training_places`), describe (one row per image, each row depending
on its image alone), compare (float32 blocks equal to the blocks of the whole matrix) and its search.
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np

from placebench.adapters import DescriptorAdapter, Matcher, Matches, NearestSearch, SequenceSearch, search_distances
from placebench.adapters.validation import ContractViolation, check_distance_matrix, check_features
from placebench.adapters.validation import check_matches as check_matches_form

SIZES = ((32, 64), (32, 48))


def synthetic_route(n: int, *, height: int = 32, width: int = 64, seed: int = 0, colour: bool = False) -> np.ndarray:
    """A smooth random "route": n distinct, slowly changing grey images, uint8 (n, height, width);
    with ``colour``, RGB images (n, height, width, 3), each channel a route of its own."""
    if colour:
        return np.stack([synthetic_route(n, height=height, width=width, seed=seed + 101 * k) for k in range(3)],
                        axis=-1)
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
    if issubclass(cls, DescriptorAdapter):
        search = cls().search
        assert isinstance(search, (NearestSearch, SequenceSearch)), (
            f"{cls.__name__}.search must be NearestSearch() or SequenceSearch(params), got {search!r}")
        if cls.fits:
            assert cls.fit is not DescriptorAdapter.fit, f"{cls.__name__} declares fits = True but does not implement fit()"
        assert cls.fits or not cls.fit_needs_places, f"{cls.__name__} declares fit_needs_places without fits = True"


def _unchanged(arrays: list[np.ndarray], copies: list[np.ndarray], stage: str) -> None:
    assert all(np.array_equal(a, c) for a, c in zip(arrays, copies)), f"adapter modified its input images ({stage})"


def _violation(check, *args, **kwargs):
    try:
        return check(*args, **kwargs)
    except ContractViolation as exc:
        raise AssertionError(str(exc)) from None


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to float32 rounding, as :func:`~placebench.adapters.validation.check_reproducible` accepts."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= 1e-4 * np.maximum(np.abs(a), np.abs(b)) + 1e-6))


def training_images(*, height: int, width: int, n: int = 24, colour: bool = False) -> np.ndarray:
    """Training images for :meth:`~placebench.adapters.DescriptorAdapter.fit`: a route of their own
    (never the images the contract then matches)."""
    return synthetic_route(n, height=height, width=width, seed=7, colour=colour)


def training_places(n: int):
    """The places of the n :func:`training_images` (a route moving 4 pixels a frame): the frame
    number, the next and previous frames potential positives, frames more than 3 away negatives."""
    from placebench.adapters.places import TrainingPlaces

    return TrainingPlaces(np.arange(n, dtype=np.float64)[:, None], positive_within=1, negative_beyond=3, unit="frames")


def _fit(adapter: DescriptorAdapter, training: np.ndarray) -> None:
    """``adapter.fit`` as the fit job calls it: with places only where the adapter needs them."""
    if adapter.fit_needs_places:
        adapter.fit(training, places=training_places(len(training)))
    else:
        adapter.fit(training)


def check_fit(cls: type[DescriptorAdapter]) -> None:
    """The fit stage of the default variant of ``cls`` (which declares ``fits``):

    - describe before fit (or load_model) is refused with an exception;
    - fit leaves its training images unchanged, and ``fitted_model`` gives named numeric arrays;
    - two fits on the same images give the same arrays (deterministic);
    - a new instance given those arrays (read-only) by ``load_model`` describes as the fitted one.
    """
    from placebench.adapters.fit import _checked_model
    from placebench.adapters.validation import read_only

    (height, width), colour = input_sizes(cls)[0], cls.input.colour
    training = training_images(height=height, width=width, colour=colour)
    images = synthetic_route(9, height=height, width=width, seed=5, colour=colour)
    try:
        cls().describe(images)
    except Exception:  # any refusal will do, as long as nothing is described
        pass
    else:
        raise AssertionError(f"{cls.__name__}.describe() ran before fit(): it must refuse to describe unfitted")
    copy = training.copy()
    fitted = cls()
    try:
        _fit(fitted, training)
        model = _checked_model(fitted.fitted_model(), describer=cls.name)
    except Exception as exc:
        raise AssertionError(f"fit() or fitted_model() raised {type(exc).__name__}: {exc}") from exc
    _unchanged([training], [copy], "fit")
    again = cls()
    _fit(again, training.copy())
    second = again.fitted_model()
    assert sorted(second) == sorted(model) and all(np.array_equal(second[k], model[k]) for k in model), (
        "fit() is not deterministic: two fits on the same images give different models")
    loaded = cls()
    loaded.load_model({name: read_only(array.copy()) for name, array in model.items()})
    assert np.array_equal(loaded.describe(images), fitted.describe(images)), (
        "an instance given the fitted model by load_model() describes otherwise than the fitted instance")


def check_stages(adapter: DescriptorAdapter, db: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Each stage of a descriptor adapter on its own; returns the distance matrix of ``db`` x ``query``.

    - fit (when declared) on :func:`training_images`, which it must leave unchanged;
    - describe: a numeric, finite array with one row per image, the input unchanged, each row
      depending on its image alone (a block of images described alone gives the same rows);
    - compare: float32 of shape (n_db, n_query), finite, the features unchanged, and any block of
      database and query rows compared alone (with the whole case's ``n_db``) gives the block of
      the whole matrix;
    - the search declared is one placebench runs (NearestSearch or SequenceSearch).
    """
    height, width = db.shape[1:3]
    if adapter.fits:
        training = training_images(height=height, width=width, colour=db.ndim == 4)
        copy = training.copy()
        try:
            _fit(adapter, training)
        except Exception as exc:
            raise AssertionError(f"fit() raised {type(exc).__name__}: {exc}") from exc
        _unchanged([training], [copy], "fit")
    copies = [db.copy(), query.copy()]
    features = []
    for images in (db, query):
        described = _violation(check_features, adapter.describe(images), n_images=len(images))
        _unchanged([db, query], copies, "describe")
        half = len(images) // 2
        for a, b in ((0, half), (half, len(images))):
            alone = adapter.describe(images[a:b].copy())
            assert isinstance(alone, np.ndarray) and alone.shape[1:] == described.shape[1:] and \
                _close(alone, described[a:b]), (
                f"describe is not per image: images {a}..{b - 1} described alone give other features than "
                "in the whole set; a frame's features must depend on its image alone")
        features.append(described)
    db_features, query_features = features
    feature_copies = [db_features.copy(), query_features.copy()]
    distances = _violation(check_distance_matrix, adapter.compare(db_features, query_features, n_db=len(db)),
                           n_db=len(db), n_query=len(query))
    assert distances.dtype == np.float32, f"compare must return float32, got {distances.dtype}"
    _unchanged([db_features, query_features], feature_copies, "compare")
    rows, cols = (len(db) // 3, len(db) - 2), (len(query) // 4, len(query) - 1)
    block = adapter.compare(db_features[rows[0]:rows[1]], query_features[cols[0]:cols[1]], n_db=len(db))
    assert isinstance(block, np.ndarray) and _close(block, distances[rows[0]:rows[1], cols[0]:cols[1]]), (
        f"compare of database rows {rows[0]}..{rows[1] - 1} and query rows {cols[0]}..{cols[1] - 1} alone is not "
        "that block of the whole matrix: a distance must depend on its pair alone (and on n_db)")
    assert isinstance(adapter.search, (NearestSearch, SequenceSearch)), f"unknown search {adapter.search!r}"
    return distances


def check_matches(adapter: Matcher, db: np.ndarray, query: np.ndarray) -> Matches:
    """Run ``adapter`` once and check its output's form; return the matches.

    The form is checked before anything else: a descriptor adapter's stages
    (:func:`check_stages`), then the matches (type, length, int64 indices in range, a finite
    score for every matched query), then that the input images were left unchanged. A descriptor
    adapter's matches must be its search over its compare's distances.
    """
    db_copy, query_copy = db.copy(), query.copy()
    distances = check_stages(adapter, db, query) if isinstance(adapter, DescriptorAdapter) else None
    try:
        found = adapter.match(db, query)
    except Exception as exc:  # the kit reports what went wrong, whatever the adapter raised
        raise AssertionError(f"match() raised {type(exc).__name__}: {exc}") from exc
    _unchanged([db, query], [db_copy, query_copy], "match")
    _violation(check_matches_form, found, n_db=len(db), n_query=len(query))
    if distances is not None:
        expected = search_distances(distances, adapter.search)
        assert np.array_equal(found.matched_db_index, expected.matched_db_index) and \
            np.array_equal(found.score, expected.score, equal_nan=True), \
            "match() is not the declared search over the compared distances"
    return found


def input_sizes(cls: type[Matcher]) -> tuple[tuple[int, int], tuple[int, int]]:
    """The (height, width) of the contract's two image sets for ``cls``: :data:`SIZES`, or for an
    adapter that declares its input size, that size and a crop of three quarters of its width (for
    a source-resolution input, its smallest width at a camera's 16:9)."""
    declared = cls.input
    if declared.source_widths is not None:
        width, height = declared.size((16, 9))
    elif declared.width is None:
        return SIZES
    else:
        width, height = declared.width, declared.height
    return (height, width), (height, width * 3 // 4)


def contract_image_sets(*, n_db: int = 40, n_query: int = 33,
                        cls: type[Matcher] | None = None) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The (database, query, true database position of each query) sets :func:`check_adapter` runs
    on: at each of :data:`SIZES` (or of the input ``cls`` declares, in colour if it does,
    :func:`input_sizes`), a smooth random route and a noisy stretch of it."""
    sets = []
    colour = cls is not None and cls.input.colour
    for height, width in (SIZES if cls is None else input_sizes(cls)):
        db = synthetic_route(n_db, height=height, width=width, seed=1, colour=colour)
        rng = np.random.default_rng(2)
        picks = np.arange(n_query) + (n_db - n_query) // 2
        noisy = db[picks].astype(np.int16) + rng.integers(-3, 4, size=db[picks].shape)
        sets.append((db, np.clip(noisy, 0, 255).astype(np.uint8), picks))
    return sets


def check_adapter(cls: type[Matcher], *, n_db: int = 40, n_query: int = 33, min_accuracy: float = 0.8) -> None:
    """The whole contract for the default variant of ``cls``.

    Checks the class, then on smooth random routes of 64x32 and 48x32 images (or of the input the
    adapter declares, in colour if it does) with n_db != n_query:
    form of the output first (dtype, shape, finiteness, index range), no mutation of inputs,
    determinism, and that a query traversal made of a
    stretch of the database's own images with slight noise is matched to the right places: at least
    half of the queries matched, and at least ``min_accuracy`` of the matches right.
    """
    check_class(cls)
    if issubclass(cls, DescriptorAdapter) and cls.fits:
        check_fit(cls)
    adapter = cls()
    for db, query, picks in contract_image_sets(n_db=n_db, n_query=n_query, cls=cls):
        height, width = db.shape[1:3]
        first = check_matches(adapter, db, query)
        second = check_matches(adapter, db, query)
        assert np.array_equal(first.matched_db_index, second.matched_db_index), "matches differ between two runs"
        assert np.array_equal(first.score, second.score, equal_nan=True), "scores differ between two runs"
        matched = first.matched_db_index >= 0
        assert matched.mean() >= 0.5, f"only {matched.mean():.2f} of the queries matched at {width}x{height}"
        accuracy = float(np.mean(first.matched_db_index[matched] == picks[matched]))
        assert accuracy >= min_accuracy, f"only {accuracy:.2f} of the matches right at {width}x{height}"
