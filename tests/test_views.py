import numpy as np
import pytest

from placebench.protocols.views import VIEWS, apply_view, view


def test_crop_geometry_matches_the_paper():
    # golden: database columns 9..56 (1-based inclusive), query shifted right by S
    assert view("crop48-s0").db_columns == (8, 56)
    assert view("crop48-s6").query_columns == (14, 62)
    assert VIEWS == ("full", "crop48-s0", "crop48-s1", "crop48-s2", "crop48-s4", "crop48-s6", "offset40")


def test_offset40_crops_are_offset_by_40_percent():
    spec = view("offset40", width=64)
    assert spec.db_columns == (0, 38) and spec.query_columns == (26, 64)
    images = np.zeros((1, 32, 64), np.uint8)
    db, query = apply_view(images, images, "offset40")
    assert db.shape == query.shape == (1, 32, 38)


def test_apply_view_crops_each_side():
    images = np.arange(2 * 32 * 64, dtype=np.int64).reshape(2, 32, 64).astype(np.uint8)
    db, query = apply_view(images, images, "crop48-s2")
    assert db.shape == (2, 32, 48) and query.shape == (2, 32, 48)
    np.testing.assert_array_equal(db, images[:, :, 8:56])
    np.testing.assert_array_equal(query, images[:, :, 10:58])
    full_db, full_query = apply_view(images, images, "full")
    assert full_db is images and full_query is images


def test_unknown_view_and_too_narrow_images():
    images = np.zeros((1, 32, 40), np.uint8)
    with pytest.raises(KeyError):
        view("crop48-s3")
    with pytest.raises(ValueError, match="exceed the image width"):
        apply_view(images, images, "crop48-s0")


# -- views declared in a benchmark definition -------------------------------------------------------

from placebench.protocols.views import DEFAULT_VIEW_SETS, VIEWPOINT, misfit, parse_views, views_of_sets  # noqa: E402


def test_the_default_views_are_the_crop_shift_series_and_the_offset_in_todays_order():
    assert DEFAULT_VIEW_SETS == {VIEWPOINT: ("crop48-s0", "crop48-s1", "crop48-s2", "crop48-s4", "crop48-s6",
                                             "offset40")}
    assert views_of_sets(DEFAULT_VIEW_SETS, [VIEWPOINT]) == VIEWS
    specs = parse_views(None)
    assert [specs[name].at(64).shift for name in VIEWS[1:6]] == [0, 1, 2, 4, 6]
    assert all(specs[name].at(64).is_crop_shift for name in VIEWS[1:6])
    assert not specs["offset40"].at(64).is_crop_shift and specs["offset40"].at(64).offset


def test_declared_windows_in_pixels_fractions_and_offsets_at_a_128_pixel_width():
    specs = parse_views({
        "crop96-s8": {"db": [16, 112], "query": [24, 120]},
        "middle": {"db": {"fraction": [0.25, 0.75]}, "query": {"fraction": [0.25, 0.75]}},
        "offset30": {"offset": 0.3},
        "query-right": {"query": {"fraction": [0.5, 1]}},
    })
    crop = specs["crop96-s8"].at(128)
    assert (crop.db_columns, crop.query_columns, crop.shift) == ((16, 112), (24, 120), 8)
    assert crop.is_crop_shift
    # 0.25 * 128 = 32, 0.75 * 128 = 96
    middle = specs["middle"].at(128)
    assert (middle.db_columns, middle.query_columns, middle.shift) == ((32, 96), (32, 96), 0)
    # round(0.3 * 128) = round(38.4) = 38: the database keeps 0..89, the query 38..127
    offset = specs["offset30"].at(128)
    assert (offset.db_columns, offset.query_columns, offset.shift, offset.offset) == ((0, 90), (38, 128), 38, True)
    # a side without a window is uncropped
    right = specs["query-right"].at(128)
    assert (right.db_columns, right.query_columns) == (None, (64, 128)) and not right.is_crop_shift
    images = np.arange(128, dtype=np.uint8)[None, None, :].repeat(64, axis=1)
    db, query = apply_view(images, images, right)
    assert db is images and query.shape == (1, 64, 64) and query[0, 0, 0] == 64
    # the defaults stay known beside the declared views
    assert specs["offset40"].at(128).query_columns == (51, 128)


def test_a_view_set_lists_full_first_then_each_view_once_in_set_order():
    sets = {"a": ("x", "y"), "b": ("y", "z")}
    assert views_of_sets(sets, ["b", "a"]) == ("full", "y", "z", "x")
    assert views_of_sets(sets, []) == ("full",)


def test_misfit_names_the_side_and_the_columns():
    specs = parse_views({"crop96-s8": {"db": [16, 112], "query": [24, 120]}, "empty": {"db": [5, 5]}})
    assert misfit(specs["crop96-s8"].at(128), width=128) is None
    assert misfit(specs["crop96-s8"].at(118), width=118) == (
        "frames.width 118 is too narrow for view 'crop96-s8': its query crop takes columns 24..119")
    assert misfit(specs["empty"].at(64), width=64) == (
        "view 'empty': its database crop takes columns 5..4: no column at all")
