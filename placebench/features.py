"""The describe stage in files: a descriptor adapter's features of one side of a case in one
column window, computed once and read by every tile, view and adapter that needs them.

A case side (``db`` or ``query``) seen through a view's column window (:mod:`placebench.views`:
``full``, or ``xL-R`` for columns ``L .. R-1``) is described once per describer: the variant whose
describe stage it is (``hog`` for both ``hog`` and ``seq(hog)``, :func:`describer_spec`). One
describe job reads a side's frames once and writes every window its views see
(:func:`side_windows`): ``<case features dir>/<side>/<describer>/<window>.npy`` (row i for frame i) with
their provenance beside them in ``<window>.json``: the describer and its parameters, the frames
(file and SHA-256 of their pixels), the window, and the features' shape and dtype. A window the
adapter cannot match (too small) is not described: its ``.npy`` holds no rows and its provenance
says why (``not_run``).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from placebench.atomic import atomic_path, write_json
from placebench.errors import InputError
from placebench.views import View, view, view_name

SIDES = ("db", "query")
FULL_WINDOW = "full"
_WINDOW = re.compile(r"^x(?P<left>\d+)-(?P<right>\d+)$")


def window_name(columns: tuple[int, int] | None) -> str:
    """``full`` for no crop, ``xL-R`` for columns ``L .. R-1``."""
    return FULL_WINDOW if columns is None else f"x{columns[0]}-{columns[1]}"


def window_columns(name: str) -> tuple[int, int] | None:
    """Inverse of :func:`window_name`; ``ValueError`` for a name that is neither."""
    if name == FULL_WINDOW:
        return None
    found = _WINDOW.match(name)
    if not found or int(found["left"]) >= int(found["right"]):
        raise ValueError(f"not a column window: {name!r} (expected 'full' or 'xL-R' with L < R)")
    return int(found["left"]), int(found["right"])


def view_windows(name: str | View, *, width: int) -> tuple[str, str]:
    """(database window, query window) of view ``name`` (a :class:`~placebench.views.View`, or a
    default view's name) for images ``width`` columns wide."""
    spec = view(name, width=width)
    return window_name(spec.db_columns), window_name(spec.query_columns)


def describer_spec(spec: str) -> str:
    """The variant whose describe stage ``spec`` uses: the inner variant of ``seq(<variant>)``."""
    from placebench.registry import inner_spec

    return inner_spec(spec) or spec


def describer_name(spec: str) -> str:
    """The folder name of the features ``spec`` reads: its describer's output name."""
    from placebench.registry import output_name

    return output_name(describer_spec(spec))


def feature_file(directory: str | Path, *, side: str, describer: str, window: str) -> str:
    return f"{directory}/{side}/{describer}/{window}.npy"


def provenance_file(features: str | Path) -> Path:
    return Path(features).with_suffix(".json")


def case_feature_files(directory: str | Path, *, describer: str, views: Sequence[str | View],
                       width: int) -> dict[str, tuple[str, str]]:
    """view -> (database features file, query features file) of a case whose features live in
    ``directory``, for images ``width`` columns wide."""
    files = {}
    for spec in views:
        db_window, query_window = view_windows(spec, width=width)
        files[view_name(spec)] = (feature_file(directory, side="db", describer=describer, window=db_window),
                       feature_file(directory, side="query", describer=describer, window=query_window))
    return files


# -- writing ---------------------------------------------------------------------------------------


def _pixels_digest(images: np.ndarray) -> str:
    digest = hashlib.sha256((",".join(map(str, images.shape)) + ";").encode())
    digest.update(np.ascontiguousarray(images).tobytes())
    return digest.hexdigest()


def side_windows(side: str, *, views: Sequence[str | View], width: int) -> list[str]:
    """The distinct windows the views see of one side (``db`` or ``query``), in view order; the
    views are :class:`~placebench.views.View` objects (a benchmark's
    :meth:`~placebench.benchmark.Benchmark.views_of`) or default views' names."""
    found = [view_windows(name, width=width)[SIDES.index(side)] for name in views]
    return list(dict.fromkeys(found))


def describe_frames(describer: str, frames: str | Path, *, outputs: Mapping[str, str | Path]) -> None:
    """Describe the frames of a frame table through each column window of ``outputs`` (window ->
    features file) and write the features and their provenance (the describe job). An adapter
    that must be fitted is refused: benchmark definitions do not give training data."""
    from placebench.frametable import read_frame_table
    from placebench.registry import make_adapter
    from placebench.tiles import is_tiled
    from placebench.validation import AdapterError, guard, read_only

    with guard(describer):
        adapter = make_adapter(describer)
    if not is_tiled(adapter):
        raise AdapterError(f"adapter {describer!r} declares no describe stage (it only implements match())")
    if adapter.fits:
        raise AdapterError(f"adapter {describer!r} must be fitted on training images before it describes, and the "
                           "benchmark definition names no training data")
    windows = {}
    for window, out in outputs.items():
        try:
            windows[window] = window_columns(window)
        except ValueError as exc:
            raise InputError(out, str(exc)) from None
    table = read_frame_table(frames)
    for window, columns in windows.items():
        images = read_only(table.images)
        if columns is not None:
            if columns[1] > images.shape[2]:
                raise InputError(frames, f"window {window} exceeds the image width {images.shape[2]}")
            images = images[:, :, columns[0]:columns[1]]
        _write_features(adapter, describer, images, frames=frames, window=window, out=outputs[window])


def _write_features(adapter, describer: str, images: np.ndarray, *, frames: str | Path, window: str,
                    out: str | Path) -> None:
    from placebench.tiles import describe_images
    from placebench.validation import guard

    provenance = {"describer": describer, "parameters": adapter.parameters(), "frames": str(frames),
                  "frames_sha256": _pixels_digest(images), "window": window, "n_frames": len(images)}
    reason = adapter.cannot_match(images.shape[2], images.shape[1])
    if reason:
        features = np.zeros((0,), np.float32)
        provenance["not_run"] = reason
    else:
        with guard(describer, view=f"window {window}"):
            features = describe_images(adapter, images)
    provenance.update({"shape": list(features.shape), "dtype": str(features.dtype)})
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp, open(tmp, "wb") as handle:
        np.save(handle, np.ascontiguousarray(features), allow_pickle=False)
    write_json(provenance, provenance_file(out))


# -- reading ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Features:
    """A features file: the rows (memory-mapped; None when the window was not run) and why not."""

    rows: np.ndarray | None
    not_run: str | None
    provenance: dict


def read_features(path: str | Path, *, n_frames: int) -> Features:
    """A features file and its provenance, checked to hold ``n_frames`` rows (unless not run)."""
    try:
        provenance = json.loads(provenance_file(path).read_text())
        rows = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(path, f"not a features file with its provenance ({exc})") from exc
    if not isinstance(provenance, dict) or provenance.get("n_frames") != n_frames:
        raise InputError(path, f"describes {provenance.get('n_frames') if isinstance(provenance, dict) else '?'} "
                               f"frames, the case has {n_frames}")
    if provenance.get("not_run"):
        return Features(None, str(provenance["not_run"]), provenance)
    if rows.ndim < 1 or len(rows) != n_frames or list(rows.shape) != provenance.get("shape"):
        raise InputError(path, f"holds features of shape {rows.shape}, its provenance says {provenance.get('shape')} "
                               f"for {n_frames} frames")
    return Features(rows, None, provenance)


def read_case_features(files: dict[str, tuple[str | Path, str | Path]], *, n_db: int,
                       n_query: int) -> dict[str, tuple[Features, Features]]:
    """view -> (database features, query features) of a case, each file read once."""
    cache: dict[tuple[str, int], Features] = {}

    def read(path, n):
        key = (str(path), n)
        if key not in cache:
            cache[key] = read_features(path, n_frames=n)
        return cache[key]

    return {name: (read(db, n_db), read(query, n_query)) for name, (db, query) in files.items()}


def not_run_reason(pair: tuple[Features, Features]) -> str | None:
    """Why a view cannot be matched from its features; None if it can."""
    return pair[0].not_run or pair[1].not_run
