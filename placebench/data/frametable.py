"""The frame table: one traversal stored once, as Parquet.

Columns:

- ``frame_index`` (int64): position of the frame in the traversal's own numbering
  (for a video, the index of the extracted frame; for an image folder, the number in the file name).
- ``timestamp_s`` (float64): time of the frame in seconds from the start of the traversal
  (NaN where unknown, e.g. an image folder without timestamps).
- ``source_sha256`` (string): SHA-256 of the source file the frame came from.
- ``pixels`` (fixed-size binary of ``height * width`` bytes, or ``height * width * 3`` for colour):
  the grey image, or its RGB pixels, row-major, uint8.

Schema metadata under the key ``placebench`` (JSON) holds ``width``, ``height``, ``channels``
(only for colour frames: 3) and the ``recipe`` that produced the table (source path, extraction
options).
"""

from __future__ import annotations

import hashlib
import importlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from placebench.atomic import atomic_path
from placebench.errors import InputError


class _ImportedOnUse:
    """A module imported when one of its attributes is first used: reading an image folder needs
    :class:`FrameTable`, not Parquet, and pyarrow takes longer to import than such a read."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attribute: str) -> Any:
        return getattr(importlib.import_module(self._name), attribute)


pa, pq = _ImportedOnUse("pyarrow"), _ImportedOnUse("pyarrow.parquet")

METADATA_KEY = b"placebench"


@dataclass(frozen=True)
class FrameTable:
    """Frames of one traversal.

    Attributes
    ----------
    images : ndarray of uint8, shape (N, H, W) (grey) or (N, H, W, 3) (colour, RGB)
    frame_index : ndarray of int64, shape (N,)
    timestamp_s : ndarray of float64, shape (N,)
    source_sha256 : ndarray of str, shape (N,)
    recipe : dict describing how the table was produced.
    """

    images: np.ndarray
    frame_index: np.ndarray
    timestamp_s: np.ndarray
    source_sha256: np.ndarray
    recipe: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.images)
        colour = self.images.ndim == 4 and self.images.shape[3] == 3
        if not (self.images.ndim == 3 or colour) or self.images.dtype != np.uint8:
            raise ValueError("images must be uint8 of shape (N, H, W) or (N, H, W, 3)")
        for name in ("frame_index", "timestamp_s", "source_sha256"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} has {len(getattr(self, name))} entries for {n} images")

    def __len__(self) -> int:
        return len(self.images)

    @property
    def height(self) -> int:
        return int(self.images.shape[1])

    @property
    def width(self) -> int:
        return int(self.images.shape[2])

    def select(self, positions: np.ndarray) -> "FrameTable":
        """Return a new table with the rows at ``positions`` (0-based)."""
        positions = np.asarray(positions, dtype=np.int64)
        return FrameTable(
            images=self.images[positions],
            frame_index=self.frame_index[positions],
            timestamp_s=self.timestamp_s[positions],
            source_sha256=self.source_sha256[positions],
            recipe=dict(self.recipe),
        )


def sha256_file(path: str | Path, chunk: int = 1 << 20) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def write_frame_table(table: FrameTable, path: str | Path) -> None:
    """Write ``table`` to ``path`` (Parquet) atomically."""
    n, h, w = table.images.shape[:3]
    channels = table.images.shape[3] if table.images.ndim == 4 else 1
    pixels = pa.FixedSizeBinaryArray.from_buffers(
        pa.binary(h * w * channels), n, [None, pa.py_buffer(np.ascontiguousarray(table.images).tobytes())]
    )
    arrow = pa.table(
        {
            "frame_index": pa.array(table.frame_index, pa.int64()),
            "timestamp_s": pa.array(table.timestamp_s, pa.float64()),
            "source_sha256": pa.array([str(s) for s in table.source_sha256], pa.string()),
            "pixels": pixels,
        }
    )
    meta = {"width": w, "height": h, "recipe": table.recipe, **({"channels": channels} if channels != 1 else {})}
    arrow = arrow.replace_schema_metadata({METADATA_KEY: json.dumps(meta, sort_keys=True).encode()})
    with atomic_path(path) as tmp:
        pq.write_table(arrow, tmp, compression="zstd")


#: Arrow's fixed-width number types by name, and numpy's.
_NUMPY_TYPES = {"int64": np.int64, "int32": np.int32, "double": np.float64, "float": np.float32}


def read_parquet_table(path: str | Path, *, columns: list[str] | None = None):
    """The pyarrow Table of the Parquet file ``path`` (only ``columns``, if given). Not
    ``pq.read_table``: its dataset module imports pandas (see :func:`numeric_column`)."""
    with pq.ParquetFile(path) as handle:
        return handle.read(columns=columns)


def numeric_column(table, name: str) -> np.ndarray:
    """Column ``name`` of ``table``, numbers without nulls, as a new numpy array (N,).

    Read from the Arrow buffers: pyarrow's own conversion to numpy imports pandas, and the
    workflow's many short jobs would each pay that import (about 0.2 s) for nothing.
    """
    column = table.column(name)  # of a pyarrow.Table
    dtype = _NUMPY_TYPES.get(str(column.type))
    if dtype is None or column.null_count:
        return column.to_numpy()
    size = np.dtype(dtype).itemsize
    parts = [np.frombuffer(chunk.buffers()[1], dtype=dtype, count=len(chunk), offset=chunk.offset * size)
             for chunk in column.chunks if len(chunk)]
    return np.concatenate(parts) if parts else np.zeros(0, dtype)


def arrow_numbers(values: np.ndarray, *, nan_is_null: bool = False):
    """A pyarrow array of the numbers ``values`` (N,) (a dtype of :data:`_NUMPY_TYPES`), built on
    their buffer (``pyarrow.array`` imports pandas, see :func:`numeric_column`); with
    ``nan_is_null``, NaN values are nulls."""
    values = np.ascontiguousarray(values)
    name = next((key for key, dtype in _NUMPY_TYPES.items() if np.dtype(dtype) == values.dtype), None)
    if name is None or values.ndim != 1:
        raise ValueError(f"expected numbers of shape (N,) and a type of {sorted(_NUMPY_TYPES)}, got "
                         f"{values.dtype} {values.shape}")
    validity, missing = None, 0
    if nan_is_null and values.dtype.kind == "f" and np.isnan(values).any():
        absent = np.isnan(values)
        validity, missing = pa.py_buffer(np.packbits(~absent, bitorder="little").tobytes()), int(absent.sum())
    return pa.Array.from_buffers(pa.type_for_alias(name), len(values), [validity, pa.py_buffer(values.tobytes())],
                                 null_count=missing)


def read_frame_table(path: str | Path) -> FrameTable:
    """Read a frame table written by :func:`write_frame_table`."""
    path = Path(path)
    try:
        arrow = read_parquet_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise InputError(path, f"not a readable frame table ({exc})") from exc
    raw_meta = (arrow.schema.metadata or {}).get(METADATA_KEY)
    if raw_meta is None:
        raise InputError(path, "Parquet file has no placebench frame-table metadata")
    meta = json.loads(raw_meta)
    h, w, channels = int(meta["height"]), int(meta["width"]), int(meta.get("channels", 1))
    column = arrow.column("pixels").combine_chunks()
    n = len(column)
    buffer = column.buffers()[1]
    size = h * w * channels
    images = np.frombuffer(buffer, dtype=np.uint8, count=n * size, offset=column.offset * size)
    return FrameTable(
        images=images.reshape((n, h, w) if channels == 1 else (n, h, w, channels)).copy(),
        frame_index=numeric_column(arrow, "frame_index").astype(np.int64),
        timestamp_s=numeric_column(arrow, "timestamp_s").astype(np.float64),
        source_sha256=np.asarray(arrow.column("source_sha256").to_pylist(), dtype=object),
        recipe=meta.get("recipe", {}),
    )
