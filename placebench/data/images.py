"""Reading a folder of images as a frame table, the way OpenSeqSLAM reads its datasets.

Files ending in ``.png``, ``.jpg`` or ``.jpeg`` (any case) are read in the order of the frame
number in their names (the last run of digits: ``frame2`` before ``frame10``); a name without a
number, or two files with one number, is refused unless file-name order is asked for
explicitly (``order="name"``). Colour
images become grey with Matlab's ``rgb2gray`` weights (so R = G = B stays unchanged); images of
another size than 64x32 are resized to 64x32 with FFmpeg's default scaler (bicubic), as the
frames rule does, in one FFmpeg run per folder. An optional crop ``(x1, y1, x2, y2)`` -
**1-based, inclusive**, as OpenSeqSLAM's - is applied after the resize.
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

import cv2
import ffmpeg
import imageio_ffmpeg
import numpy as np

from placebench.adapters.seqslam.preprocess import RGB2GRAY_WEIGHTS, crop_box_slices, rgb_to_grey
from placebench.data.frametable import FrameTable
from placebench.errors import InputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
#: (width, height) every image is brought to.
SIZE = (64, 32)
_NUMBER = re.compile(r"(\d+)(?!.*\d)")


ORDERS = ("number", "name")


def _is_image_name(name: str) -> bool:
    return not name.startswith(".") and os.path.splitext(name)[1].lower() in IMAGE_SUFFIXES


def image_files(folder: str | Path, *, order: str = "number") -> list[Path]:
    """The PNG and JPEG files of ``folder`` in frame-number order (``order="number"``) or in
    file-name order (``order="name"``).

    Raises InputError naming the folder when it holds no images, or when ``order="number"`` and a
    name has no number or two names have the same number; naming the entry when an image name
    is a directory or a broken symbolic link.
    """
    if order not in ORDERS:
        raise ValueError(f"order must be one of {', '.join(ORDERS)}, got {order!r}")
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "is not a folder of images")
    with os.scandir(folder) as listing:  # the entries' types come with the listing: no stat per file
        found = sorted((e for e in listing if _is_image_name(e.name)), key=lambda e: e.name)
    entries = [folder / entry.name for entry in found]
    for entry, path in zip(found, entries):
        if entry.is_dir():
            raise InputError(path, "is a directory, not an image")
        if not entry.is_file():
            raise InputError(path, "is not a regular file" if path.exists() else "is a broken symbolic link")
    if not entries:
        raise InputError(folder, f"contains no images ({', '.join(IMAGE_SUFFIXES)})")
    if order == "name" or len(entries) == 1:
        return entries
    numbered: dict[int, Path] = {}
    for entry in entries:
        found = _NUMBER.search(entry.stem)
        if found is None:
            raise InputError(folder, f"image {entry.name!r} has no frame number in its name; number every image "
                                     "(frame order is the number's order) or read in file-name order explicitly")
        number = int(found.group(1))
        if number in numbered:
            raise InputError(folder, f"images {numbered[number].name!r} and {entry.name!r} have the same frame "
                                     f"number {number}; number every image once or read in file-name order explicitly")
        numbered[number] = entry
    return [numbered[n] for n in sorted(numbered)]


def decode_colour(data: bytes, path: str | Path) -> np.ndarray:
    """Decode PNG or JPEG bytes to an RGB uint8 image (H, W, 3) (grey images get three equal
    channels); InputError naming ``path`` if unreadable."""
    if not data:
        raise InputError(path, "is an empty file (0 bytes), not an image")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(path, "is not a readable PNG or JPEG image")
    return np.ascontiguousarray(image[:, :, ::-1])


def decode_grey(data: bytes, path: str | Path) -> np.ndarray:
    """Decode PNG or JPEG bytes to a grey uint8 image (H, W); InputError naming ``path`` if unreadable."""
    if not data:
        raise InputError(path, "is an empty file (0 bytes), not an image")
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise InputError(path, f"is not a readable PNG or JPEG image ({str(exc).strip().splitlines()[-1]})") from exc
    if image is None:
        raise InputError(path, "is not a readable PNG or JPEG image")
    if image.dtype != np.uint8:
        raise InputError(path, f"has {image.dtype} pixels; only 8-bit images are supported")
    if image.ndim == 3 and image.shape[2] in (3, 4):
        if (image[:, :, 0] == image[:, :, 1]).all() and (image[:, :, 1] == image[:, :, 2]).all():
            return np.ascontiguousarray(image[:, :, 0])  # rgb2gray leaves R = G = B unchanged (tests/test_images.py)
        return rgb_to_grey(np.ascontiguousarray(image[:, :, 2::-1]))
    if image.ndim == 3:
        return np.ascontiguousarray(image[:, :, 0])
    return image


def frame_numbers(files: list[Path]) -> np.ndarray:
    """The number in each file name (its last run of digits) when every name has a distinct one,
    else the positions 0..N-1; int64 (N,)."""
    numbers = [_NUMBER.search(p.stem) for p in files]
    if all(numbers) and len({int(m.group(1)) for m in numbers}) == len(files):
        return np.array([int(m.group(1)) for m in numbers], np.int64)
    return np.arange(len(files), dtype=np.int64)


def resize(images: np.ndarray, *, size: tuple[int, int] = SIZE) -> np.ndarray:
    """Resize grey frames with FFmpeg's default scaler (bicubic), all in one FFmpeg run.

    Parameters
    ----------
    images : ndarray of uint8, shape (N, H, W), or (N, H, W, 3) for RGB frames
    size : (width, height) of the result.

    Returns
    -------
    ndarray of uint8, shape (N, height, width) (RGB: (N, height, width, 3))
    """
    count, height, width = images.shape[:3]
    channels = images.shape[3] if images.ndim == 4 else 1
    pix_fmt = "gray" if channels == 1 else "rgb24"
    out_w, out_h = size
    stream = (
        ffmpeg.input("pipe:", format="rawvideo", pix_fmt=pix_fmt, s=f"{width}x{height}")
        .output("pipe:", format="rawvideo", pix_fmt=pix_fmt, s=f"{out_w}x{out_h}")
        .global_args("-hide_banner", "-nostdin", "-loglevel", "error")
    )
    try:
        stdout, _ = stream.run(
            cmd=imageio_ffmpeg.get_ffmpeg_exe(),
            input=np.ascontiguousarray(images).tobytes(),
            capture_stdout=True,
            capture_stderr=True,
        )
    except ffmpeg.Error as exc:
        raise RuntimeError(f"FFmpeg could not resize the frames: {exc.stderr.decode(errors='replace').strip()}") from exc
    if len(stdout) != count * out_w * out_h * channels:
        raise RuntimeError(f"FFmpeg returned {len(stdout)} bytes for {count} frames of {out_w}x{out_h}")
    shape = (count, out_h, out_w) if channels == 1 else (count, out_h, out_w, channels)
    return np.frombuffer(stdout, np.uint8).reshape(shape).copy()


def read_image_folder(
    folder: str | Path, *, crop: tuple[int, int, int, int] | None = None, size: tuple[int, int] = SIZE,
    order: str = "number", colour: bool = False,
) -> FrameTable:
    """Read every PNG/JPEG image of ``folder`` as grey frames (with ``colour``, RGB frames) of
    ``size`` (width, height).

    Parameters
    ----------
    folder : the folder; its images must all have one size.
    crop : optional ``(x1, y1, x2, y2)``, 1-based and inclusive, applied after the resize.
    size : (width, height) to resize to when the images have another size.
    order : ``"number"`` (frame-number order, see :func:`image_files`) or ``"name"`` (file-name order).
    colour : keep the RGB pixels (uint8 (N, h, w, 3)) instead of making them grey.

    Returns
    -------
    FrameTable with images uint8 (N, h, w), frame_index (the number in each file name, else the
    position), timestamp_s NaN, source_sha256 of each file, and the recipe.

    Raises InputError naming the file for an unreadable image or one whose size differs from the
    first image's, and naming the folder when it has no images or the crop is outside the image.
    """
    folder = Path(folder)
    files = image_files(folder, order=order)
    frames, digests = [], []
    for path in files:
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise InputError(path, f"cannot be read ({exc.strerror or exc})") from exc
        image = decode_colour(data, path) if colour else decode_grey(data, path)
        if frames and image.shape != frames[0].shape:
            h0, w0 = frames[0].shape[:2]
            raise InputError(
                path, f"is {image.shape[1]}x{image.shape[0]} but {files[0].name} is {w0}x{h0}; all images of a folder must have one size"
            )
        frames.append(image)
        digests.append(hashlib.sha256(data).hexdigest())
    images = np.stack(frames)
    original = (images.shape[2], images.shape[1])
    if original != tuple(size):
        images = resize(images, size=size)
    if crop is not None:
        try:
            rows, cols = crop_box_slices(crop, height=images.shape[1], width=images.shape[2])
        except ValueError as exc:
            raise InputError(folder, str(exc)) from exc
        images = np.ascontiguousarray(images[:, rows, cols])
    recipe = {
        "source": str(folder),
        "files": len(files),
        **({"colour": "RGB as decoded by OpenCV"} if colour else
           {"grey": f"rgb2gray weights {list(RGB2GRAY_WEIGHTS)}, rounded half away from zero"}),
        "original_size": list(original),
        "resize": None if original == tuple(size) else {"to": list(size), "tool": "ffmpeg", "scaler": "default (bicubic)"},
        "crop": None if crop is None else [int(v) for v in crop],
        "crop_convention": "x1,y1,x2,y2 1-based inclusive",
        "order": order,
    }
    return FrameTable(
        images=images,
        frame_index=frame_numbers(files),
        timestamp_s=np.full(len(files), np.nan),
        source_sha256=np.array(digests, dtype=object),
        recipe=recipe,
    )
