"""Image folders as a careless or hostile user hands them over: unpadded names, names without a
number, a number used twice, empty files, directories and broken links with image names."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from placebench.data.images import image_files, read_image_folder
from placebench.errors import InputError


def frame(value: int) -> np.ndarray:
    image = np.zeros((32, 64), np.uint8)
    image[:, value % 64] = 255  # a bright column that tells the frames apart
    return image


def write_frames(folder, names):
    folder.mkdir(exist_ok=True)
    for value, name in enumerate(names):
        assert cv2.imwrite(str(folder / name), frame(value))


def test_unpadded_names_are_read_in_frame_number_order(tmp_path):
    # Written in the order 1, 2, ..., 12; as text the names sort frame1, frame10, frame11, frame12, frame2, ...
    names = [f"frame{i}.png" for i in range(1, 13)]
    write_frames(tmp_path, names)
    table = read_image_folder(tmp_path)
    assert table.frame_index.tolist() == list(range(1, 13))
    bright = [int(np.argmax(image[0])) for image in table.images]
    assert bright == list(range(12)), "frames must come in the order of their numbers, not of their names as text"


def test_file_name_order_only_when_asked_for(tmp_path):
    write_frames(tmp_path, ["frame1.png", "frame10.png", "frame2.png"])
    assert [p.name for p in image_files(tmp_path, order="name")] == ["frame1.png", "frame10.png", "frame2.png"]
    assert [p.name for p in image_files(tmp_path)] == ["frame1.png", "frame2.png", "frame10.png"]


def test_a_name_without_a_number_is_refused_naming_it(tmp_path):
    write_frames(tmp_path, ["frame1.png", "frame2.png", "cover.png"])
    with pytest.raises(InputError, match=r"'cover.png' has no frame number") as info:
        read_image_folder(tmp_path)
    assert info.value.path == str(tmp_path)
    assert len(read_image_folder(tmp_path, order="name")) == 3


def test_a_number_used_twice_is_refused_naming_both_files(tmp_path):
    write_frames(tmp_path, ["a-0007.png", "b-7.png"])
    with pytest.raises(InputError, match=r"'a-0007.png' and 'b-7.png' have the same frame number 7"):
        read_image_folder(tmp_path)


def test_zero_byte_image_is_named(tmp_path):
    write_frames(tmp_path, ["f1.png"])
    (tmp_path / "f2.png").write_bytes(b"")
    with pytest.raises(InputError, match="empty file") as info:
        read_image_folder(tmp_path)
    assert info.value.path == str(tmp_path / "f2.png")


def test_directory_with_an_image_name_is_named(tmp_path):
    write_frames(tmp_path, ["f1.png"])
    (tmp_path / "x2.png").mkdir()
    with pytest.raises(InputError, match="is a directory") as info:
        read_image_folder(tmp_path)
    assert info.value.path == str(tmp_path / "x2.png")


def test_broken_symlink_is_named(tmp_path):
    write_frames(tmp_path, ["f1.png"])
    os.symlink(tmp_path / "gone.png", tmp_path / "f2.png")
    with pytest.raises(InputError, match="broken symbolic link") as info:
        read_image_folder(tmp_path)
    assert info.value.path == str(tmp_path / "f2.png")


def test_unreadable_file_is_named(tmp_path):
    if os.geteuid() == 0:
        # root reads any file whatever its mode: a directory entry that cannot be opened stands in
        os.mkfifo(tmp_path / "f2.png")
        write_frames(tmp_path, ["f1.png"])
        with pytest.raises(InputError, match="not a regular file") as info:
            read_image_folder(tmp_path)
    else:
        write_frames(tmp_path, ["f1.png", "f2.png"])
        os.chmod(tmp_path / "f2.png", 0)
        with pytest.raises(InputError, match="cannot be read") as info:
            read_image_folder(tmp_path)
    assert info.value.path == str(tmp_path / "f2.png")
