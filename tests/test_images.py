"""Reading image folders: grey conversion, FFmpeg resize, crop, frame numbers, bad input."""

from __future__ import annotations

import hashlib
import subprocess

import cv2
import imageio_ffmpeg
import numpy as np
import pytest

from placebench.adapters.seqslam.preprocess import RGB2GRAY_WEIGHTS
from placebench.data.images import read_image_folder
from placebench.errors import InputError


def write_png(path, image):
    assert cv2.imwrite(str(path), image)
    return path


def test_grey_pngs_are_read_unchanged_in_file_name_order(tmp_path):
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (3, 32, 64), dtype=np.uint8)
    for number, image in zip((30, 10, 20), images):
        write_png(tmp_path / f"images-{number:05d}.png", image)
    (tmp_path / "notes.txt").write_text("not an image")
    table = read_image_folder(tmp_path)
    np.testing.assert_array_equal(table.images, images[[1, 2, 0]])
    np.testing.assert_array_equal(table.frame_index, [10, 20, 30])
    assert np.all(np.isnan(table.timestamp_s))
    expected = hashlib.sha256((tmp_path / "images-00010.png").read_bytes()).hexdigest()
    assert table.source_sha256[0] == expected
    assert table.recipe["resize"] is None


def test_rgb_with_equal_channels_stays_the_same_grey(tmp_path):
    grey = np.random.default_rng(1).integers(0, 256, (32, 64), dtype=np.uint8)
    write_png(tmp_path / "a.png", np.dstack([grey, grey, grey]))
    np.testing.assert_array_equal(read_image_folder(tmp_path).images[0], grey)


def test_colour_uses_rgb2gray_weights(tmp_path):
    rgb = np.zeros((32, 64, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 200, 100, 50  # R, G, B
    write_png(tmp_path / "a.png", rgb[..., ::-1])  # OpenCV writes BGR
    expected = np.floor(200 * RGB2GRAY_WEIGHTS[0] + 100 * RGB2GRAY_WEIGHTS[1] + 50 * RGB2GRAY_WEIGHTS[2] + 0.5)
    assert np.all(read_image_folder(tmp_path).images[0] == expected)


def test_jpeg_is_read(tmp_path):
    image = np.full((32, 64), 90, np.uint8)
    assert cv2.imwrite(str(tmp_path / "a.JPG"), image)
    table = read_image_folder(tmp_path)
    assert table.images.shape == (1, 32, 64) and np.abs(table.images.astype(int) - 90).max() <= 1
    np.testing.assert_array_equal(table.frame_index, [0])


def test_other_sizes_are_resized_like_ffmpeg_does(tmp_path):
    rng = np.random.default_rng(2)
    images = [rng.integers(0, 256, (48, 100), dtype=np.uint8) for _ in range(3)]
    paths = [write_png(tmp_path / f"f{i}.png", image) for i, image in enumerate(images)]
    table = read_image_folder(tmp_path)
    assert table.images.shape == (3, 32, 64)
    assert table.recipe["resize"]["to"] == [64, 32]
    for path, resized in zip(paths, table.images):
        direct = subprocess.run(
            [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path), "-s", "64x32", "-f", "rawvideo", "-pix_fmt", "gray", "-"],
            capture_output=True,
            check=True,
        ).stdout
        np.testing.assert_array_equal(resized, np.frombuffer(direct, np.uint8).reshape(32, 64))
    # A resize, not a crop: a horizontal ramp stays a ramp over the whole width.
    ramp = np.tile(np.linspace(0, 255, 128).astype(np.uint8), (64, 1))
    (tmp_path / "ramp").mkdir()
    write_png(tmp_path / "ramp" / "r.png", ramp)
    row = read_image_folder(tmp_path / "ramp").images[0, 16].astype(int)
    assert row[0] < 10 and row[-1] > 245 and np.all(np.diff(row) >= 0)


def test_crop_is_one_based_and_inclusive(tmp_path):
    image = np.arange(32 * 64, dtype=np.int64).reshape(32, 64) % 251
    write_png(tmp_path / "a.png", image.astype(np.uint8))
    table = read_image_folder(tmp_path, crop=(9, 1, 56, 32))
    assert table.images.shape == (1, 32, 48)
    np.testing.assert_array_equal(table.images[0], image[:, 8:56])
    assert read_image_folder(tmp_path, crop=(1, 2, 1, 2)).images[0, 0, 0] == image[1, 0]


@pytest.mark.parametrize("crop", [(0, 1, 10, 10), (1, 1, 65, 32), (1, 5, 64, 33)])
def test_crop_outside_the_image_names_the_folder(tmp_path, crop):
    write_png(tmp_path / "a.png", np.zeros((32, 64), np.uint8))
    with pytest.raises(InputError, match="outside the 64x32 image") as info:
        read_image_folder(tmp_path, crop=crop)
    assert info.value.path == str(tmp_path)


def test_inverted_crop_says_so(tmp_path):
    write_png(tmp_path / "a.png", np.zeros((32, 64), np.uint8))
    with pytest.raises(InputError, match=r"10,1,9,32 is inverted \(x2 < x1\)") as info:
        read_image_folder(tmp_path, crop=(10, 1, 9, 32))
    assert info.value.path == str(tmp_path)


def test_mixed_sizes_name_the_odd_file(tmp_path):
    write_png(tmp_path / "a1.png", np.zeros((32, 64), np.uint8))
    write_png(tmp_path / "b2.png", np.zeros((40, 64), np.uint8))
    with pytest.raises(InputError, match="one size") as info:
        read_image_folder(tmp_path)
    assert info.value.path == str(tmp_path / "b2.png")


def test_unreadable_image_is_named(tmp_path):
    write_png(tmp_path / "a1.png", np.zeros((32, 64), np.uint8))
    (tmp_path / "b2.png").write_bytes(b"\x89PNG but truncated")
    with pytest.raises(InputError, match="not a readable") as info:
        read_image_folder(tmp_path)
    assert info.value.path == str(tmp_path / "b2.png")


def test_empty_or_missing_folder_is_an_error(tmp_path):
    (tmp_path / "readme.txt").write_text("no images here")
    with pytest.raises(InputError, match="contains no images"):
        read_image_folder(tmp_path)
    with pytest.raises(InputError, match="not a folder"):
        read_image_folder(tmp_path / "missing")


def test_reads_the_shared_nordland_folder(shared_dir):
    table = read_image_folder(shared_dir / "data" / "nordland-64x32" / "winter")
    assert table.images.shape == (1788, 32, 64)
    assert table.frame_index[0] == 10 and np.all(np.diff(table.frame_index) > 0)
    first = cv2.imread(str(shared_dir / "data" / "nordland-64x32" / "winter" / "images-00010.png"))
    np.testing.assert_array_equal(table.images[0], first[..., 0])


def test_rgb2gray_leaves_every_equal_channel_value_unchanged():
    # The reader takes one channel of an R = G = B image instead of converting it: exact because the
    # weights sum to 1, so every grey level v gives round(v * (wR + wG + wB)) = v.
    from placebench.adapters.seqslam.preprocess import rgb_to_grey

    levels = np.arange(256, dtype=np.uint8)
    np.testing.assert_array_equal(rgb_to_grey(np.stack([levels] * 3, axis=-1)), levels)


def test_rgba_with_equal_colour_channels_ignores_alpha(tmp_path):
    grey = np.random.default_rng(3).integers(0, 256, (32, 64), dtype=np.uint8)
    alpha = np.random.default_rng(4).integers(0, 256, (32, 64), dtype=np.uint8)
    write_png(tmp_path / "a.png", np.dstack([grey, grey, grey, alpha]))
    np.testing.assert_array_equal(read_image_folder(tmp_path).images[0], grey)
