"""Results bundles: one benchmark run's results, self-describing, that merge with others.

A bundle is a folder:

- ``bundle.json``: the schema version, the benchmark's definition (title, description, frames,
  ground truth, protocols, experiments, statistics), its adapters (label, family, parameters), the
  dataset's input checksums, a checksum of each case's ground truth, and the provenance (commit,
  package versions, the machine);
- ``metrics.parquet``, ``curves.parquet``, ``queries.parquet``: the run's tables
  (:func:`placebench.pipeline.evaluate`);
- ``frames/*.png``: sample frames of each traversal and, for the ranked protocol, the query,
  matched and true database frame of a few queries (the site's gallery);
- ``figures/*.png``: the loop-closure distance matrices and the route map, where the benchmark
  has them;
- in ``bundle.json`` also each adapter's cost as its runs measured it, with the machine it was
  measured on (:mod:`placebench.reporting.costs`); a merged site keeps every row's machine.

Bundles of one benchmark merge when their dataset checksums, ground truth and protocol
definitions agree (:func:`merge_bundles`); otherwise the merge is refused naming the bundle.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from placebench.atomic import atomic_path, write_json
from placebench.errors import InputError
from placebench.reporting.costs import MEASURES as COST_MEASURES

SCHEMA_VERSION = 1
TABLES = ("metrics", "curves", "queries")
#: Sample frames per traversal and gallery queries (correct and wrong) per adapter in a bundle.
SAMPLES_PER_TRAVERSAL = 4
GALLERY_PER_OUTCOME = 2

_TEXT = {"type": "string"}
_OBJECT = {"type": "object"}
SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "placebench results bundle",
    "type": "object",
    "required": ["schema_version", "benchmark", "adapters", "dataset", "ground_truth", "provenance", "tables"],
    "properties": {
        "schema_version": {"const": SCHEMA_VERSION},
        "benchmark": {
            "type": "object",
            "required": ["name", "title", "description", "dataset", "frames", "ground_truth", "protocols",
                         "experiments", "statistics", "ranked_protocol"],
            "properties": {"name": {"type": "string", "minLength": 1}, "title": _TEXT, "description": _TEXT,
                           "dataset": _TEXT, "frames": _OBJECT, "ground_truth": _OBJECT,
                           "protocols": _OBJECT, "experiments": _OBJECT, "statistics": _OBJECT,
                           "ranked_protocol": _TEXT},
        },
        "adapters": {
            "type": "object",
            "minProperties": 1,
            "additionalProperties": {
                "type": "object", "required": ["spec", "label", "family", "parameters"],
                "properties": {"spec": _TEXT, "label": _TEXT, "family": _TEXT, "parameters": _OBJECT},
            },
        },
        "dataset": {"type": "object", "required": ["inputs"],
                    "properties": {"inputs": {"type": "object", "additionalProperties": _TEXT}}},
        "ground_truth": {"type": "object", "additionalProperties": _TEXT},
        "provenance": {"type": "object", "required": ["git_commit", "packages", "machine"],
                       "properties": {"git_commit": _TEXT, "packages": _OBJECT, "machine": _OBJECT}},
        "tables": {"type": "object", "required": list(TABLES), "additionalProperties": _TEXT},
        "samples": {"type": "object", "additionalProperties": {"type": "array", "items": _TEXT}},
        "costs": {"type": "object", "required": ["machine", "adapters"], "properties": {
            "machine": {"type": "object", "required": ["cpu", "cores"]},
            "adapters": {"type": "object", "additionalProperties": {
                "type": "object", "properties": {key: {"type": ["number", "null"], "minimum": 0}
                                                 for key in COST_MEASURES}}}}},
        "figures": {"type": "object", "properties": {
            "route_map": {"type": ["string", "null"]},
            "distance_matrices": {"type": "array", "items": {
                "type": "object", "required": ["sequence", "adapter", "label", "image"],
                "properties": {"sequence": _TEXT, "adapter": _TEXT, "label": _TEXT, "image": _TEXT}}},
            "pair_matrices": {"type": "array", "items": {
                "type": "object", "required": ["protocol", "pair", "describer", "label", "image"],
                "properties": {"protocol": _TEXT, "pair": _TEXT, "describer": _TEXT, "label": _TEXT,
                               "image": _TEXT}}}}},
        "gallery": {"type": "array", "items": {
            "type": "object", "required": ["protocol", "pair", "adapter", "query", "correct", "images"],
            "properties": {"images": {"type": "array", "items": _TEXT, "minItems": 3, "maxItems": 3}}}},
    },
}


@dataclass(frozen=True)
class Bundle:
    """A bundle read from ``path``: its description (``bundle.json``) and its tables."""

    path: Path
    meta: dict
    metrics: pd.DataFrame
    curves: pd.DataFrame
    queries: pd.DataFrame

    @property
    def benchmark(self) -> str:
        return self.meta["benchmark"]["name"]


def machine() -> dict:
    """The machine a run was made on: platform, processor and CPU count (no host name)."""
    return {"platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor() or "unknown", "cpus": os.cpu_count() or 0,
            "python": platform.python_version()}


def family(adapter: str) -> str:
    """The adapter family of an output name: ``seqslam-ds20`` -> ``seqslam``, ``seq-sad`` -> ``seq``."""
    return adapter.split("-", 1)[0]


def ground_truth_digest(path: str | Path) -> str:
    """SHA-256 of a case's ground truth by content (sizes and the true pairs), not by file bytes."""
    from placebench.truth.groundtruth import read_ground_truth

    truth = read_ground_truth(path)
    digest = hashlib.sha256(f"{truth.n_db} {truth.n_query} {truth.kind}\n".encode())
    digest.update(np.ascontiguousarray(truth.query_pos, dtype="<i8").tobytes())
    digest.update(np.ascontiguousarray(truth.db_pos, dtype="<i8").tobytes())
    return digest.hexdigest()


def _png(image: np.ndarray, path: Path) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")


def export_bundle(bench, *, metrics: str | Path, curves: str | Path, queries: str | Path, frames: dict[str, str],
                  cases: dict[tuple[str, str], str], provenance: dict, out: str | Path, costs: dict | None = None,
                  figures: dict | None = None) -> None:
    """Write the bundle of one benchmark run into the folder ``out``.

    Parameters
    ----------
    bench : the :class:`placebench.protocols.benchmark.Benchmark`.
    metrics, curves, queries : the benchmark's collected tables (Parquet).
    frames : traversal -> its frame table at the benchmark's rate (the sample frames).
    cases : (protocol, pair) -> the case folder (``db.parquet``, ``query.parquet``, ``gt.parquet``).
    provenance : the report's provenance (:func:`placebench.pipeline.make_report`).
    costs : the run's cost record (:func:`placebench.reporting.costs.measure_costs`); None: not measured.
    figures : ``route_map`` (a PNG or None), ``distance_matrices`` (``sequence``, ``adapter``,
        ``label``, ``path`` of each loop-closure picture) and ``pair_matrices`` (``protocol``,
        ``pair``, ``describer``, ``label``, ``path`` of each case's distance matrix).
    """
    from placebench.adapters.registry import display_label, output_name
    from placebench.data.frametable import read_frame_table
    from placebench.truth.groundtruth import read_ground_truth

    out = Path(out)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    tables = {name: pd.read_parquet(path) for name, path in
              (("metrics", metrics), ("curves", curves), ("queries", queries))}
    for name, table in tables.items():
        with atomic_path(out / f"{name}.parquet") as tmp:
            table.to_parquet(tmp, index=False)
    samples = {}
    for traversal, path in sorted(frames.items()):
        images = read_frame_table(path).images
        picks = np.unique(np.linspace(0, len(images) - 1, SAMPLES_PER_TRAVERSAL).round().astype(int))
        samples[traversal] = []
        for k in picks:
            name = f"frames/{traversal}-{k}.png"
            _png(images[k], out / name)
            samples[traversal].append(name)
    protocol = bench.ranked_protocol()
    gallery = []
    found = tables["queries"]
    for (case_protocol, pair), folder in sorted(cases.items()):
        if case_protocol != protocol:
            continue
        db = read_frame_table(Path(folder) / "db.parquet").images
        query = read_frame_table(Path(folder) / "query.parquet").images
        truth = read_ground_truth(Path(folder) / "gt.parquet")
        rows = found[(found["protocol"] == protocol) & (found["pair"] == pair) & (found["view"] == "full")
                     & found["positive"].astype(bool)]
        for adapter, mine in rows.groupby("adapter", sort=True):
            mine = mine.sort_values("query")
            for correct in (True, False):
                chosen = mine[mine["correct"].astype(bool) == correct]
                picks = chosen.iloc[np.unique(np.linspace(0, len(chosen) - 1, GALLERY_PER_OUTCOME).round()
                                              .astype(int))] if len(chosen) else chosen
                for row in picks.itertuples():
                    q, matched = int(row.query), int(row.matched)
                    true = truth.true_matches(q)
                    if not 0 <= matched < len(db) or not len(true):
                        continue
                    names = [f"frames/{pair}-q{q}.png", f"frames/{pair}-db{matched}.png",
                             f"frames/{pair}-db{int(true[len(true) // 2])}.png"]
                    for name, image in zip(names, (query[q], db[matched], db[int(true[len(true) // 2])])):
                        if not (out / name).exists():
                            _png(image, out / name)
                    gallery.append({"protocol": protocol, "pair": pair, "adapter": adapter, "query": q,
                                    "correct": bool(correct), "images": names})
    copied = {"route_map": None, "distance_matrices": [], "pair_matrices": []}
    figures = figures or {}
    if figures.get("route_map"):
        copied["route_map"] = _copy_figure(figures["route_map"], out / "figures" / "route_map.png", out)
    for item in figures.get("distance_matrices", []):
        name = f"figures/loops-{item['sequence']}-{item['adapter']}.png"
        copied["distance_matrices"].append({"sequence": item["sequence"], "adapter": item["adapter"],
                                            "label": item["label"], "image": _copy_figure(item["path"], out / name, out)})
    for item in figures.get("pair_matrices", []):
        name = f"figures/pair-{item['protocol']}-{item['pair']}-{item['describer']}.png"
        copied["pair_matrices"].append({key: item[key] for key in ("protocol", "pair", "describer", "label")}
                                       | {"image": _copy_figure(item["path"], out / name, out)})
    meta = {
        "schema_version": SCHEMA_VERSION,
        "benchmark": {
            "name": bench.name, "title": bench.title, "description": bench.description, "dataset": bench.dataset,
            "frames": bench.frames, "ground_truth": bench.ground_truth, "protocols": bench.protocols,
            "experiments": bench.experiments, "statistics": provenance.get("statistics", bench.statistics),
            "ranked_protocol": protocol,
            **_views_meta(bench, protocol),
        },
        "adapters": {output_name(spec): {"spec": spec, "label": display_label(spec), "family": family(output_name(spec)),
                                         "parameters": provenance["adapters"].get(output_name(spec), {})}
                     for spec in bench.adapters},
        "dataset": {"inputs": provenance["inputs"]},
        "ground_truth": {f"{p}/{pair}": ground_truth_digest(Path(folder) / "gt.parquet")
                         for (p, pair), folder in sorted(cases.items())},
        "provenance": {"git_commit": provenance["git_commit"], "packages": provenance["packages"],
                       "machine": machine(), "definition": str(bench.source)},
        "tables": {name: f"{name}.parquet" for name in TABLES},
        "samples": samples,
        "gallery": gallery,
        "figures": copied,
    }
    if costs is not None:
        meta["costs"] = {"machine": costs["machine"], "protocol": costs["protocol"], "views": costs["views"],
                         "measured_by": costs["measured_by"],
                         "adapters": {name: record for name, record in costs["adapters"].items()
                                      if name in meta["adapters"]}}
    write_json(meta, out / "bundle.json")


def _copy_figure(source: str | Path, target: Path, root: Path) -> str:
    """Copy a figure into the bundle; its name relative to the bundle folder."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp:
        shutil.copyfile(source, tmp)
    return target.relative_to(root).as_posix()


def read_bundle(path: str | Path) -> Bundle:
    """Read and validate a bundle folder; InputError naming it if it is not a valid bundle."""
    import jsonschema

    path = Path(path)
    description = path / "bundle.json"
    if not description.is_file():
        raise InputError(path, "is not a results bundle (no bundle.json)")
    try:
        meta = json.loads(description.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(description, f"is not JSON: {exc}") from None
    try:
        jsonschema.validate(meta, SCHEMA)
    except jsonschema.ValidationError as exc:
        where = "/".join(str(p) for p in exc.absolute_path) or "(top level)"
        raise InputError(path, f"does not match the bundle schema at {where}: {exc.message}") from None
    tables = {}
    for name in TABLES:
        table_path = path / meta["tables"][name]
        if not table_path.is_file():
            raise InputError(path, f"lacks its {name} table {meta['tables'][name]}")
        tables[name] = pd.read_parquet(table_path)
    return Bundle(path, meta, **tables)


def _views_meta(bench, protocol: str) -> dict:
    """The ranked protocol's views and crop-shift series, where the definition changes them from the
    default ones (a bundle of the default views is as it always was)."""
    from placebench.protocols.views import VIEWS

    if bench.view_names(protocol) == VIEWS and [v.name for v in bench.crop_series()] == list(VIEWS[1:6]):
        return {}
    return {"views": {"run": list(bench.view_names(protocol)),
                      "crop_series": [{"name": v.name, "db_columns": list(v.db_columns),
                                       "query_columns": list(v.query_columns), "shift": v.shift}
                                      for v in bench.crop_series()]}}


#: Parts of a bundle that must be equal for two bundles of one benchmark to merge.
_MUST_AGREE = {
    "dataset checksums": lambda m: m["dataset"]["inputs"],
    "ground truth": lambda m: m["ground_truth"],
    "protocol definitions": lambda m: {key: m["benchmark"][key] for key in
                                       ("frames", "ground_truth", "protocols", "ranked_protocol", "statistics")}
                                      | {"views": m["benchmark"].get("views")},
}


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True)


def _differences(first: dict, other: dict) -> list[str]:
    if isinstance(first, dict) and isinstance(other, dict):
        keys = sorted(set(first) | set(other))
        return [k for k in keys if _canonical(first.get(k)) != _canonical(other.get(k))]
    return []


def merge_bundles(bundles: list[Bundle]) -> dict[str, list[Bundle]]:
    """Bundles grouped by benchmark (in name order), after checking each group can be merged.

    Raises
    ------
    InputError
        naming the bundle whose dataset checksums, ground truth or protocol definitions differ
        from the first bundle of its benchmark, or that repeats an adapter another bundle has.
    """
    groups: dict[str, list[Bundle]] = {}
    for bundle in bundles:
        groups.setdefault(bundle.benchmark, []).append(bundle)
    for name, group in groups.items():
        first = group[0]
        seen = {adapter: first.path for adapter in first.meta["adapters"]}
        for bundle in group[1:]:
            for what, part in _MUST_AGREE.items():
                if _canonical(part(bundle.meta)) != _canonical(part(first.meta)):
                    keys = _differences(part(first.meta), part(bundle.meta))
                    detail = f" ({', '.join(keys)})" if keys else ""
                    raise InputError(bundle.path, f"benchmark {name!r}: its {what} differ{detail} from those of "
                                                  f"{first.path}; bundles of one benchmark merge only when they agree")
            for adapter in bundle.meta["adapters"]:
                if adapter in seen:
                    raise InputError(bundle.path, f"benchmark {name!r}: adapter {adapter!r} is also in {seen[adapter]}")
                seen[adapter] = bundle.path
    return dict(sorted(groups.items()))
