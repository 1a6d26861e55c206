import numpy as np
import pytest

from placebench.views import VIEWS, apply_view, view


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
