"""Preprocessing of OpenSeqSLAM: grey conversion, crop, patch normalisation."""

from __future__ import annotations

import numpy as np

from placebench.adapters.seqslam import kernels

#: Matlab's rgb2gray weights for R, G, B (they sum to 1 up to 1e-15, so R = G = B stays unchanged).
RGB2GRAY_WEIGHTS = (0.298936021293775, 0.587043074451121, 0.114020904255103)


def round_half_away(values: np.ndarray) -> np.ndarray:
    """Round to the nearest integer, halves away from zero (Matlab's ``round``); float64 in and out."""
    magnitude = np.abs(values)
    whole = np.floor(magnitude)
    rounded = whole + (magnitude - whole >= 0.5)
    return np.copysign(rounded, values)


def rgb_to_grey(images: np.ndarray) -> np.ndarray:
    """Grey conversion as Matlab's ``rgb2gray`` of uint8 images.

    Parameters
    ----------
    images : ndarray of uint8, shape (..., H, W, 3) in R, G, B order, or (..., H, W) already grey.

    Returns
    -------
    ndarray of uint8, shape (..., H, W)
    """
    if images.dtype != np.uint8:
        raise ValueError(f"images must be uint8, got {images.dtype}")
    if images.shape[-1] != 3:
        return images.copy()
    red, green, blue = (images[..., c].astype(np.float64) for c in range(3))
    grey = red * RGB2GRAY_WEIGHTS[0] + green * RGB2GRAY_WEIGHTS[1] + blue * RGB2GRAY_WEIGHTS[2]
    return np.clip(round_half_away(grey), 0, 255).astype(np.uint8)


def crop_box_slices(box: tuple[int, int, int, int], *, height: int, width: int) -> tuple[slice, slice]:
    """Row and column slices of a crop ``(x1, y1, x2, y2)``: 1-based, inclusive, as OpenSeqSLAM's.

    Raises ``ValueError`` when the box is not inside a ``height`` x ``width`` image.
    """
    if len(box) != 4:
        raise ValueError(f"a crop is four numbers x1,y1,x2,y2, got {box!r}")
    x1, y1, x2, y2 = (int(v) for v in box)
    if x2 < x1 or y2 < y1:
        side = "x2 < x1" if x2 < x1 else "y2 < y1"
        raise ValueError(f"crop x1,y1,x2,y2 = {x1},{y1},{x2},{y2} is inverted ({side}): it holds no pixel; "
                         "corners are 1-based and inclusive, top-left first")
    if not (1 <= x1 <= x2 <= width and 1 <= y1 <= y2 <= height):
        raise ValueError(
            f"crop x1,y1,x2,y2 = {x1},{y1},{x2},{y2} (1-based, inclusive) is outside the {width}x{height} image"
        )
    return slice(y1 - 1, y2), slice(x1 - 1, x2)


def crop(images: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """Crop every image to ``box = (x1, y1, x2, y2)``, 1-based and inclusive.

    Parameters
    ----------
    images : ndarray, shape (N, H, W)

    Returns
    -------
    ndarray, shape (N, y2 - y1 + 1, x2 - x1 + 1), a contiguous copy.
    """
    rows, cols = crop_box_slices(box, height=images.shape[1], width=images.shape[2])
    return np.ascontiguousarray(images[:, rows, cols])


def patch_normalise(images: np.ndarray, *, patch_size: int = 8, flat_to_127: bool = False) -> np.ndarray:
    """OpenSeqSLAM's patch normalisation.

    Each pixel p of every non-overlapping ``patch_size`` square tile becomes
    ``127 + round((p - mean) / std)`` (sample std, round half away from zero, computed in
    float64, saturated to uint8). A tile of zero variance gives NaN, which uint8 stores as 0;
    ``flat_to_127`` maps it to 127 instead. Pixels beyond the last whole tile keep their value.

    Parameters
    ----------
    images : ndarray of uint8, shape (N, H, W)

    Returns
    -------
    ndarray of uint8, shape (N, H, W)
    """
    if images.dtype != np.uint8 or images.ndim != 3:
        raise ValueError(f"images must be uint8 of shape (N, H, W), got {images.dtype} {images.shape}")
    if patch_size < 1:
        raise ValueError(f"patch_size must be positive, got {patch_size}")
    count, height, width = images.shape
    if height < patch_size or width < patch_size:
        raise ValueError(f"{width}x{height} images are smaller than one {patch_size}x{patch_size} patch: patch "
                         "normalisation would leave every pixel unchanged; use larger images or a smaller patch size")
    src = np.ascontiguousarray(images).reshape(count, height * width)
    out = np.empty_like(src)
    path, module = kernels.path_number(), kernels.native()
    tasks = [
        (path, src[a:b], out[a:b], height, width, int(patch_size), bool(flat_to_127))
        for a, b in kernels.split_range(count, 4 * kernels.thread_count())
    ]
    kernels.run_parallel(module.patch_normalise, tasks)
    return out.reshape(count, height, width)
