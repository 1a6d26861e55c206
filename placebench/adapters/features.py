"""The describe stage in files: a descriptor adapter's features of one traversal, at one frame
rate, through each column window its cases see, computed once and read by every case, tile, view
and adapter that needs them.

A traversal's frames at one rate (a frame table) serve several case sides: the database of two
season pairs, the query of a third, both sides of an alternate-frame split. Each side sees the
frames through the column windows of the views (:mod:`placebench.protocols.views`: ``full``, or ``xL-R``
for columns ``L .. R-1``; :func:`side_windows`). One describe job per (traversal, rate,
describer) reads the frames once and describes, through each window, the frames of the sides
that see it, in the traversal's order; the describer is the variant whose describe stage it is
(``hog`` for both ``hog`` and ``seq(hog)``, :func:`describer_spec`). It writes, in its folder,

- ``<window>.npy``: the features, one row per described frame;
- ``<window>.frames.npy``: the frame index (int64, the frame table's ``frame_index``) of each row;
- ``<window>.json``: the provenance: the describer and its parameters, the frames (file and
  SHA-256 of the pixels described), the window, the case sides, and the features' shape and dtype.

A case side takes its rows by frame index (:func:`read_side_features`). A window the adapter
cannot match (too small) is not described: its ``.npy`` holds no rows and its provenance says why
(``not_run``). Features of a frame depend on its image alone (the adapter contract), so they do
not depend on which other frames the job describes.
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
from placebench.protocols.views import View, view, view_name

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


@dataclass(frozen=True)
class FrameSelection:
    """The frames of a traversal that its cases use, when not all: the rows whose number, taken
    modulo ``step``, is one of ``residues``; the number is the row's ``frame_index`` (``by="frame"``,
    source frame numbers at a video's native rate) or its position in the table (``by="position"``).
    A protocol that uses a few frames of a long traversal (the alternate-frame split) names them so."""

    step: int
    residues: tuple[int, ...]
    by: str = "frame"

    def __post_init__(self) -> None:
        if self.by not in ("frame", "position") or self.step < 1 or not self.residues or any(
                not 0 <= r < self.step for r in self.residues) or list(self.residues) != sorted(set(self.residues)):
            raise ValueError(f"not a frame selection: {self}")

    def argument(self) -> str:
        """The describe stage's ``--select`` text: ``<by>:<step>:<r1>,<r2>,...``."""
        return f"{self.by}:{self.step}:{','.join(map(str, self.residues))}"

    @classmethod
    def parse(cls, text: str) -> "FrameSelection":
        """Inverse of :meth:`argument`; ``ValueError`` for any other text."""
        found = re.fullmatch(r"(frame|position):(\d+):(\d+(?:,\d+)*)", text)
        if not found:
            raise ValueError(f"not a frame selection: {text!r} (expected frame|position:STEP:R1,R2,...)")
        return cls(int(found[2]), tuple(int(r) for r in found[3].split(",")), found[1])

    def positions(self, frame_index: np.ndarray) -> np.ndarray:
        """Positions of the selected rows of a table whose frame indices are ``frame_index``."""
        numbers = np.asarray(frame_index, np.int64) if self.by == "frame" else np.arange(len(frame_index))
        return np.flatnonzero(np.isin(numbers % self.step, self.residues))


def union_selection(selections: Sequence[FrameSelection | None]) -> FrameSelection | None:
    """One selection holding every frame of ``selections``: None (every frame) if any is None or
    they differ in step or numbering, else their residues together."""
    if not selections or any(s is None for s in selections):
        return None
    if len({(s.step, s.by) for s in selections}) > 1:
        return None
    first = selections[0]
    return FrameSelection(first.step, tuple(sorted({r for s in selections for r in s.residues})), first.by)


def input_columns(columns: tuple[int, int] | None, *, width: int, input_width: int) -> tuple[int, int] | None:
    """Columns ``L .. R-1`` of frames ``width`` wide, in frames of the same images ``input_width``
    wide (an adapter's declared input): each edge scaled and rounded to the nearest column."""
    if columns is None or input_width == width:
        return columns
    return int(round(columns[0] * input_width / width)), int(round(columns[1] * input_width / width))


def view_windows(name: str | View, *, width: int) -> tuple[str, str]:
    """(database window, query window) of view ``name`` (a :class:`~placebench.protocols.views.View`, or a
    default view's name) for images ``width`` columns wide."""
    spec = view(name, width=width)
    return window_name(spec.db_columns), window_name(spec.query_columns)


def describer_spec(spec: str) -> str:
    """The variant whose describe stage ``spec`` uses: the inner variant of ``seq(<variant>)``."""
    from placebench.adapters.registry import inner_spec

    return inner_spec(spec) or spec


def describer_name(spec: str) -> str:
    """The folder name of the features ``spec`` reads: its describer's output name."""
    from placebench.adapters.registry import output_name

    return output_name(describer_spec(spec))


def feature_file(directory: str | Path, *, window: str) -> str:
    """The features file of ``window`` in a describe job's folder."""
    return f"{directory}/{window}.npy"


def provenance_file(features: str | Path) -> Path:
    return Path(features).with_suffix(".json")


def index_file(features: str | Path) -> Path:
    """The file holding the frame index of each row of ``features``."""
    return Path(features).with_suffix(".frames.npy")


def case_feature_files(db_features: str | Path, query_features: str | Path, *, views: Sequence[str | View],
                       width: int) -> dict[str, tuple[str, str]]:
    """view -> (database features file, query features file) of a case whose database and query
    traversals were described into the folders ``db_features`` and ``query_features``, for images
    ``width`` columns wide."""
    files = {}
    for spec in views:
        db_window, query_window = view_windows(spec, width=width)
        files[view_name(spec)] = (feature_file(db_features, window=db_window),
                                  feature_file(query_features, window=query_window))
    return files


def _pixels_digest(images: np.ndarray) -> str:
    digest = hashlib.sha256((",".join(map(str, images.shape)) + ";").encode())
    digest.update(np.ascontiguousarray(images).tobytes())
    return digest.hexdigest()


def frame_indices(path: str | Path) -> np.ndarray:
    """The ``frame_index`` column of a frame table, int64 (N,), without reading its pixels."""
    from placebench.data.frametable import numeric_column, read_parquet_table

    try:
        return numeric_column(read_parquet_table(path, columns=["frame_index"]), "frame_index").astype(np.int64)
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(path, f"not a readable frame table ({exc})") from exc
def side_windows(side: str, *, views: Sequence[str | View], width: int) -> list[str]:
    """The distinct windows the views see of one side (``db`` or ``query``), in view order; the
    views are :class:`~placebench.protocols.views.View` objects (a benchmark's
    :meth:`~placebench.protocols.benchmark.Benchmark.views_of`) or default views' names."""
    found = [view_windows(name, width=width)[SIDES.index(side)] for name in views]
    return list(dict.fromkeys(found))


def positions_of(index: np.ndarray, wanted: np.ndarray, *, source: str | Path, target: str | Path) -> np.ndarray:
    """Positions in ``index`` (unique frame indices of ``target``) of each frame index in
    ``wanted`` (those of ``source``); an :class:`InputError` naming ``source`` for a frame that
    ``target`` lacks."""
    wanted = np.asarray(wanted, np.int64)
    if len(index) == 0:
        order, found, missing = np.zeros(0, np.int64), np.zeros(0, np.int64), np.arange(len(wanted))
    else:
        order = np.argsort(index, kind="stable")
        found = np.minimum(np.searchsorted(index[order], wanted), len(index) - 1)
        missing = np.flatnonzero(index[order][found] != wanted)
    if len(missing):
        raise InputError(source, f"holds {len(missing)} frames that {target} lacks (first: frame index "
                                 f"{int(wanted[missing[0]])})")
    return order[found]


def describe_frames(describer: str, frames: str | Path, *, out: str | Path, windows: Sequence[str] = (),
                    sides: Sequence[tuple[str | Path, Sequence[str]]] = (), model: str | Path | None = None,
                    columns_of: int | None = None, select: FrameSelection | None = None) -> None:
    """Describe the frames of a traversal's frame table through column windows and write each
    window's features, frame indices and provenance into the folder ``out`` (the describe job).

    Each of ``windows`` is described over every frame (over the frames ``select`` names, if given); each ``(side, side windows)`` of ``sides``
    names a case side's frame table (a selection of ``frames``' rows) and the windows it sees:
    a window is described over the frames of the sides that see it, in ``frames``' order. An
    adapter that must be fitted needs ``model``, the folder its fit job wrote (:mod:`placebench.adapters.fit`).
    Windows name columns of frames ``columns_of`` wide (default: ``frames``' width); frames of an
    input of another width (an adapter's declared :class:`~placebench.adapters.Input`) are cut at
    the same places, scaled (:func:`input_columns`).
    """
    from placebench.adapters.registry import make_adapter
    from placebench.adapters.tiles import is_tiled
    from placebench.adapters.validation import AdapterError, guard, read_only
    from placebench.data.frametable import read_frame_table

    with guard(describer):
        adapter = make_adapter(describer)
    if not is_tiled(adapter):
        raise AdapterError(f"adapter {describer!r} declares no describe stage (it only implements match())")
    provenance = {}
    if adapter.fits:
        if model is None:
            raise AdapterError(f"adapter {describer!r} must be fitted on training images before it describes: give "
                               "the model its fit job wrote (the benchmark definition's training data)")
        from placebench.adapters.fit import load_model

        provenance["model"] = load_model(adapter, model, describer=describer)
    table = read_frame_table(frames)
    index = table.frame_index
    if len(np.unique(index)) != len(index):
        raise InputError(frames, "holds the same frame index twice: a case side could not say which frame it holds")
    selected = None if select is None else select.positions(index)
    chosen: dict[str, np.ndarray | None] = dict.fromkeys(windows, selected)  # None: every frame
    for side, seen in sides:
        positions = positions_of(index, frame_indices(side), source=side, target=frames)
        for window in seen:
            if window in windows:
                continue
            chosen[window] = positions if window not in chosen else np.union1d(chosen[window], positions)
    width = columns_of or table.width
    cuts = {}
    for window in chosen:
        try:
            columns = window_columns(window)
        except ValueError as exc:
            raise InputError(out, str(exc)) from None
        if columns is not None and columns[1] > width:
            raise InputError(frames, f"window {window} exceeds the image width {width}")
        cuts[window] = input_columns(columns, width=width, input_width=table.width)
    Path(out).mkdir(parents=True, exist_ok=True)
    for window, positions in chosen.items():
        positions = np.arange(len(table)) if positions is None else np.unique(positions)
        images = read_only(table.images[positions])
        columns = cuts[window]
        if columns is not None:
            images = images[:, :, columns[0]:columns[1]]
        scaled = {"input_columns": list(columns)} if columns is not None and width != table.width else {}
        _write_features(adapter, describer, images, index=index[positions],
                        provenance={**provenance, "frames": str(frames), "window": window, **scaled,
                                    **({"select": select.argument()} if select is not None and window in windows else {}),
                                    "sides": [str(side) for side, seen in sides if window in seen]},
                        out=feature_file(out, window=window))


def _write_features(adapter, describer: str, images: np.ndarray, *, index: np.ndarray, provenance: dict,
                    out: str | Path) -> None:
    from placebench.adapters.tiles import describe_images
    from placebench.adapters.validation import guard

    provenance = {"describer": describer, "parameters": adapter.parameters(), **provenance,
                  "frames_sha256": _pixels_digest(images), "n_frames": len(images)}
    reason = adapter.cannot_match(images.shape[2], images.shape[1])
    if reason:
        features = np.zeros((0,), np.float32)
        provenance["not_run"] = reason
    else:
        with guard(describer, view=f"window {provenance['window']}"):
            features = describe_images(adapter, images)
    provenance.update({"shape": list(features.shape), "dtype": str(features.dtype)})
    _save(features, out)
    _save(np.asarray(index, np.int64), index_file(out))
    write_json(provenance, provenance_file(out))


def _save(array: np.ndarray, out: str | Path) -> None:
    with atomic_path(out) as tmp, open(tmp, "wb") as handle:
        np.save(handle, np.ascontiguousarray(array), allow_pickle=False)


# -- reading ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Features:
    """The features of a case side: the described rows (memory-mapped; None when the window was
    not run, with the reason), and the positions of the side's frames among them (None: every
    row, in order). A block of the side's rows is read only when asked for (:meth:`block`)."""

    described: np.ndarray | None
    not_run: str | None
    provenance: dict
    positions: np.ndarray | None = None

    def block(self, start: int, stop: int) -> np.ndarray:
        """The side's rows ``start .. stop-1``."""
        if self.positions is None:
            return self.described[start:stop]
        return np.take(self.described, self.positions[start:stop], axis=0)

    @property
    def rows(self) -> np.ndarray | None:
        """Every row of the side (None when not run)."""
        if self.described is None:
            return None
        return self.block(0, len(self.described) if self.positions is None else len(self.positions))


def read_features(path: str | Path, *, n_frames: int | None = None) -> Features:
    """A features file (memory-mapped) and its provenance, checked against each other and, with
    ``n_frames``, to describe that many frames."""
    try:
        provenance = json.loads(provenance_file(path).read_text())
        rows = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(path, f"not a features file with its provenance ({exc})") from exc
    described = provenance.get("n_frames") if isinstance(provenance, dict) else None
    if not isinstance(described, int) or (n_frames is not None and described != n_frames):
        raise InputError(path, f"describes {described if described is not None else '?'} frames, the case has {n_frames}")
    if provenance.get("not_run"):
        return Features(None, str(provenance["not_run"]), provenance)
    if rows.ndim < 1 or len(rows) != described or list(rows.shape) != provenance.get("shape"):
        raise InputError(path, f"holds features of shape {rows.shape}, its provenance says {provenance.get('shape')} "
                               f"for {described} frames")
    return Features(rows, None, provenance)


def read_side_features(path: str | Path, *, side: str | Path) -> Features:
    """The rows of a traversal's features file (:func:`describe_frames`) that hold the frames of
    the case side whose frame table is ``side``, in the side's order."""
    found = read_features(path)
    try:
        index = np.load(index_file(path), allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise InputError(index_file(path), f"not the frame index of a features file ({exc})") from exc
    if index.ndim != 1 or len(index) != found.provenance["n_frames"]:
        raise InputError(index_file(path), f"holds {index.shape} frame indices for {found.provenance['n_frames']} "
                                           "described frames")
    positions = positions_of(index, frame_indices(side), source=side, target=path)
    if found.not_run or np.array_equal(positions, np.arange(len(index))):
        return found
    return Features(found.described, None, found.provenance, positions)


def read_case_features(files: Mapping[str, tuple[str | Path, str | Path]], *, db: str | Path,
                       query: str | Path) -> dict[str, tuple[Features, Features]]:
    """view -> (database features, query features) of the case whose sides' frame tables are ``db``
    and ``query``, each file read once."""
    cache: dict[tuple[str, str], Features] = {}

    def read(path, side):
        key = (str(path), str(side))
        if key not in cache:
            cache[key] = read_side_features(path, side=side)
        return cache[key]

    return {name: (read(db_file, db), read(query_file, query)) for name, (db_file, query_file) in files.items()}


def not_run_reason(pair: tuple[Features, Features]) -> str | None:
    """Why a view cannot be matched from its features; None if it can."""
    return pair[0].not_run or pair[1].not_run
