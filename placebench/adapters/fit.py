"""The fit stage in files: an adapter that declares ``fits`` learns from the benchmark
definition's training data once, and every describe job uses what it learned.

The training data (``training`` in the definition: traversals of the dataset at a frame rate,
never a traversal that a case queries, :func:`placebench.protocols.benchmark.training_set`) is given to the
fit job as frame tables. An adapter that declares
:attr:`~placebench.adapters.DescriptorAdapter.fit_needs_places` is also given which training frames
show the same place (:class:`~placebench.adapters.places.TrainingPlaces`), from the ground truth of
the benchmark definition: the positions files of the training traversals (GPS truth) or the frame
tables' source frame numbers (frame-synchronised truth). The job writes, into its folder, each array of the adapter's
:meth:`~placebench.adapters.DescriptorAdapter.fitted_model` as ``<name>.npy`` and ``model.json``,
its provenance: the describer and its parameters, the training frames (file, SHA-256 of their
pixels, frame count), what supervised the fit where places did (``places``: the definition, its
ground truth, the positions files and their SHA-256 or ``"frame numbers"``, the thresholds and the
number of triplets), and the arrays' shapes, dtypes and SHA-256. A describe job loads the model
(:func:`load_model`) after checking it was fitted for the same variant and parameters.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from placebench.atomic import atomic_path, write_json
from placebench.errors import InputError

MODEL_FILE = "model.json"
_ARRAY_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


def _digest(array: np.ndarray) -> str:
    digest = hashlib.sha256(f"{array.dtype.str};{','.join(map(str, array.shape))};".encode())
    digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def fit_adapter(describer: str, training: Sequence[str | Path], *, out: str | Path,
                places_from: str | Path | None = None, positions: Sequence[str | Path] = ()) -> None:
    """Fit variant ``describer`` on the frames of the ``training`` frame tables (in that order)
    and write its model into the folder ``out`` (the fit job). An adapter that declares
    ``fit_needs_places`` is given the places the ground truth of the benchmark definition
    ``places_from`` gives the training frames (from ``positions``, the positions files of the
    training traversals in the same order, for ground truth by position)."""
    from placebench.adapters.registry import make_adapter
    from placebench.adapters.validation import AdapterError, guard, read_only
    from placebench.data.frametable import read_frame_table

    with guard(describer):
        adapter = make_adapter(describer)
    if not getattr(adapter, "fits", False):
        raise AdapterError(f"adapter {describer!r} declares no fit stage")
    if not training:
        raise AdapterError(f"adapter {describer!r}: no training frames given")
    tables = [read_frame_table(path) for path in training]
    sizes = {t.images.shape[1:] for t in tables}
    if len(sizes) > 1:
        raise InputError(training[-1], f"training frames of different sizes: {sorted(sizes)}")
    images = read_only(np.concatenate([t.images for t in tables]))
    supervision = None
    if getattr(adapter, "fit_needs_places", False):
        places, supervision = training_places(describer, tables, definition=places_from, positions=positions)
    elif places_from is not None or positions:
        raise AdapterError(f"adapter {describer!r} learns from its training images alone: places are given only to "
                           "an adapter that declares fit_needs_places")
    with guard(describer, view="fit"):
        if supervision is None:
            adapter.fit(images)
        else:
            adapter.fit(images, places=places)
        model = adapter.fitted_model()
    arrays = _checked_model(model, describer=describer)
    Path(out).mkdir(parents=True, exist_ok=True)
    for name, array in arrays.items():
        with atomic_path(Path(out) / f"{name}.npy") as tmp, open(tmp, "wb") as handle:
            np.save(handle, np.ascontiguousarray(array), allow_pickle=False)
    from placebench.adapters.features import _pixels_digest

    record = {
        "describer": describer, "parameters": adapter.parameters(),
        "training": [{"frames": str(path), "frames_sha256": _pixels_digest(t.images), "n_frames": len(t)}
                     for path, t in zip(training, tables)],
    }
    if supervision is not None:
        record["places"] = supervision
    record["arrays"] = {name: {"shape": list(a.shape), "dtype": str(a.dtype), "sha256": _digest(a)}
                        for name, a in arrays.items()}
    write_json(record, Path(out) / MODEL_FILE)


def training_places(describer: str, tables: Sequence, *, definition: str | Path | None,
                    positions: Sequence[str | Path]):
    """(:class:`~placebench.adapters.places.TrainingPlaces` of the frames of ``tables``, what
    model.json records of them) from the ground truth of the benchmark ``definition``."""
    from placebench.adapters.validation import AdapterError
    from placebench.protocols.benchmark import load_benchmark

    if definition is None:
        raise AdapterError(f"adapter {describer!r} learns which training frames show the same place: give the "
                           "benchmark definition whose ground truth says so")
    bench = load_benchmark(definition)
    truth = bench.truth
    if truth.positions and len(positions) != len(tables):
        raise AdapterError(f"adapter {describer!r}: ground truth by position needs one positions file per training "
                           f"frame table; got {len(positions)} for {len(tables)}")
    if not truth.positions and positions:
        raise AdapterError(f"adapter {describer!r}: the ground truth of {definition} is not by position; its places "
                           "are the frame numbers, and no positions file is read")
    places = truth.training_places(tables, [str(p) for p in positions])
    if places is None:
        raise InputError(definition, f"ground truth of kind {bench.ground_truth['kind']!r} gives no places for the "
                                     "training frames")
    source = ([{"positions": str(p), "sha256": hashlib.sha256(Path(p).read_bytes()).hexdigest()} for p in positions]
              if truth.positions else "frame numbers")
    return places, {"definition": str(definition), "ground_truth": dict(bench.ground_truth), "from": source,
                    **places.provenance()}


def _checked_model(model: object, *, describer: str) -> dict[str, np.ndarray]:
    from placebench.adapters.validation import AdapterError

    if not isinstance(model, dict) or not model:
        raise AdapterError(f"adapter {describer!r}: fitted_model() must return a non-empty dict of arrays, "
                           f"got {type(model).__name__}")
    arrays = {}
    for name, array in sorted(model.items()):
        if not (isinstance(name, str) and _ARRAY_NAME.match(name)):
            raise AdapterError(f"adapter {describer!r}: fitted_model() names an array {name!r}; use letters, "
                               "digits, '_' and '-'")
        if not (isinstance(array, np.ndarray) and (np.issubdtype(array.dtype, np.number) or array.dtype == bool)):
            raise AdapterError(f"adapter {describer!r}: fitted_model()[{name!r}] is not a numeric array")
        arrays[name] = array
    return arrays


def load_model(adapter, folder: str | Path, *, describer: str) -> dict:
    """Give ``adapter`` (variant ``describer``) the model its fit job wrote into ``folder``;
    returns what the describe job's provenance records of it (the folder and SHA-256 of its
    ``model.json``)."""
    from placebench.adapters.validation import guard, read_only

    record = Path(folder) / MODEL_FILE
    try:
        text = record.read_text()
        provenance = json.loads(text)
        arrays = {name: np.load(Path(folder) / f"{name}.npy", allow_pickle=False)
                  for name in provenance["arrays"]}
    except (OSError, ValueError, KeyError, TypeError, EOFError) as exc:
        raise InputError(record, f"not a fitted model ({exc})") from exc
    if provenance.get("describer") != describer or provenance.get("parameters") != adapter.parameters():
        raise InputError(record, f"is the model of {provenance.get('describer')!r} with parameters "
                                 f"{provenance.get('parameters')}, not of {describer!r} with {adapter.parameters()}")
    for name, array in arrays.items():
        if _digest(array) != provenance["arrays"][name]["sha256"]:
            raise InputError(Path(folder) / f"{name}.npy", "does not hold the array its model.json describes")
    with guard(describer, view="load_model"):
        adapter.load_model({name: read_only(array) for name, array in arrays.items()})
    return {"folder": str(folder), "sha256": hashlib.sha256(text.encode()).hexdigest()}
