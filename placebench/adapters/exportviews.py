"""``placebench export-views``: the images of every case and view of a benchmark, as folders, so
that a method run elsewhere can describe (or match) exactly what the protocol needs.

For each case ``{protocol}/{pair}`` and each view of the viewpoint test it writes
``{out}/{protocol}/{pair}/{view}/db/NNNNN.png`` and ``.../query/NNNNN.png`` (the grey frames the
adapters see, cropped for the view) and one row per image set in ``{out}/manifest.csv``:
``protocol, pair, view, side, n_images, width, height, digest, descriptors`` where
``descriptors`` is the file the ``precomputed`` adapter reads for the set
(``descriptors/<digest>.npy``, :mod:`placebench.adapters.descriptors`); ``descriptors/`` already holds
each set's ``.images.csv`` index, so writing the ``.npy`` files there is all a method run
elsewhere has to do. A second table, ``matches.csv``, names per case and view the file the
``precomputed-matches`` adapter reads. The output folder appears complete or not at all.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import cv2
import pandas as pd

from placebench.adapters.descriptors import image_set_digest, matches_path, write_index
from placebench.errors import InputError
from placebench.protocols.benchmark import Benchmark, load_benchmark
from placebench.protocols.views import apply_view


def _case_tables(bench: Benchmark, case, *, data_dir: Path, work: Path):
    from placebench.data.frametable import read_frame_table
    from placebench.pipeline import build_case, extract_traversal
    from placebench.pipeline import traversal_positions

    def frames(traversal):
        path = work / f"{traversal}-{case.rate}.parquet"
        if not path.exists():
            extract_traversal(bench, traversal, case.rate, data_dir=data_dir, out=path)
        return str(path)

    def positions(traversal):
        path = work / f"{traversal}-{case.rate}.positions.parquet"
        if not path.exists():
            spec = bench.traversals[traversal]
            card = str(data_dir / spec["gps_clock_card"]) if "gps_clock_card" in spec else None
            traversal_positions(traversal, spec, frames=frames(traversal), gps=str(data_dir / spec["gps"]),
                                card=card, max_gap_s=bench.ground_truth["max_gap_s"], out=str(path))
        return str(path)

    inputs = bench.protocol(case.protocol).inputs(bench, case, data_dir=data_dir, frames=frames, positions=positions)
    out = {side: work / f"case-{side}.parquet" for side in ("db", "query", "gt")}
    build_case(bench, case, **inputs, out_db=out["db"], out_query=out["query"], out_gt=out["gt"])
    return read_frame_table(out["db"]).images, read_frame_table(out["query"]).images


def _write_images(images, folder: Path) -> None:
    folder.mkdir(parents=True)
    for i, image in enumerate(images):
        if not cv2.imwrite(str(folder / f"{i:05d}.png"), image):
            raise InputError(folder, f"could not write image {i}")


def export_views(definition: str | Path, *, data_dir: str | Path, out: str | Path) -> pd.DataFrame:
    """Write every case's and view's images under ``out``; returns the manifest (also ``manifest.csv``)."""
    bench = load_benchmark(definition)
    data_dir, out = Path(data_dir), Path(out)
    if not data_dir.is_dir():
        raise InputError(data_dir, "dataset folder not found")
    staging = out.with_name(f".{out.name}.partial")
    shutil.rmtree(staging, ignore_errors=True)
    rows, pairs = [], []
    with tempfile.TemporaryDirectory(prefix="placebench-views-") as scratch:
        for case in bench.cases():
            db, query = _case_tables(bench, case, data_dir=data_dir, work=Path(scratch))
            for spec in bench.views_of(case.protocol):
                name = spec.name
                views = dict(zip(("db", "query"), apply_view(db, query, spec)))
                for side, images in views.items():
                    _write_images(images, staging / case.protocol / case.pair / name / side)
                    digest = image_set_digest(images)
                    write_index(staging / "descriptors", images)
                    rows.append({"protocol": case.protocol, "pair": case.pair, "view": name, "side": side,
                                 "n_images": len(images), "width": images.shape[2], "height": images.shape[1],
                                 "digest": digest, "descriptors": f"descriptors/{digest}.npy"})
                pairs.append({"protocol": case.protocol, "pair": case.pair, "view": name,
                              "matches": matches_path("", views["db"], views["query"]).name})
    manifest = pd.DataFrame(rows)
    manifest.to_csv(staging / "manifest.csv", index=False)
    pd.DataFrame(pairs).to_csv(staging / "matches.csv", index=False)
    shutil.rmtree(out, ignore_errors=True)
    staging.rename(out)
    return manifest
