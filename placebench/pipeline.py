"""The functions the workflow's stages call (``placebench <stage>``, one per rule): files in, files out.

Every function writes its outputs atomically and raises :class:`~placebench.errors.InputError`
on bad input, so a failed job leaves no output behind.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from placebench.adapters import Matches
from placebench.adapters.run import NOT_RUN, RANKING_COLUMN, TABLE_META, write_arrow_table
from placebench.adapters.registry import display_label, make_adapter, output_name
from placebench.atomic import atomic_path
from placebench.data.frametable import read_frame_table, sha256_file, write_frame_table
from placebench.errors import InputError
from placebench.evaluation import metrics
from placebench.protocols.benchmark import Benchmark, Case, fps_of
from placebench.protocols.cases import write_case

def write_table(frame: pd.DataFrame, path: str | Path, *, metadata: dict | None = None) -> None:
    """Write a DataFrame as Parquet (and keep the index out), atomically, with JSON metadata."""
    write_arrow_table(pa.Table.from_pandas(frame, preserve_index=False), path, metadata=metadata)


def read_table_metadata(path: str | Path) -> dict:
    meta = pq.read_schema(path).metadata or {}
    return json.loads(meta[TABLE_META]) if TABLE_META in meta else {}


# -- frames --------------------------------------------------------------------------------------


def extract_traversal(bench: Benchmark, traversal: str, rate: str, *, data_dir: str | Path, out: str | Path,
                      input: str | None = None, select=None) -> None:
    """Frames of one traversal at ``rate`` (e.g. ``1fps``), as a frame table: the benchmark's grey
    frames, or those of the input an adapter declares (``input``, e.g. ``128x64-rgb``,
    :class:`placebench.adapters.Input`); with ``select`` (a
    :class:`~placebench.adapters.features.FrameSelection`), only the frames it names."""
    from placebench.adapters import DEFAULT_INPUT, Input

    spec = bench.traversal_source(traversal)[0]
    wanted = DEFAULT_INPUT if input is None else Input.from_name(input)
    size = wanted.size((bench.frames["width"], bench.frames["height"]))
    if wanted.source_widths is not None:
        size = wanted.source_size(source_size(spec, data_dir=data_dir))
    colour = {"colour": True} if wanted.colour else {}
    if "video" in spec:
        from placebench.data.frames import extract_frames

        table = extract_frames(Path(data_dir) / spec["video"], fps=fps_of(rate), size=size, progress=True, **colour)
    else:
        from placebench.data.images import read_image_folder

        table = read_image_folder(Path(data_dir) / spec["images"], size=size, order=spec.get("order", "number"),
                                  **colour)
    if select is not None:
        table = table.select(select.positions(table.frame_index))
        table.recipe["select"] = select.argument()
    write_frame_table(table, out)


def source_size(spec: dict, *, data_dir: str | Path) -> tuple[int, int]:
    """(width, height) of a traversal's source: its video's decoded frames, or its folder's first image."""
    if "video" in spec:
        from placebench.data.frames import probe_video

        info = probe_video(Path(data_dir) / spec["video"])
        return info.width, info.height
    from placebench.data.images import decode_grey, image_files

    first = image_files(Path(data_dir) / spec["images"], order=spec.get("order", "number"))[0]
    try:
        height, width = decode_grey(first.read_bytes(), first).shape
    except OSError as exc:
        raise InputError(first, f"cannot be read ({exc.strerror or exc})") from exc
    return width, height


def video_clock(traversal: str, spec: dict, *, card: str | Path | None) -> float:
    """GPS time of day (s) at the video's t = 0: given in the definition, or read from a data card."""
    if card is None:
        return float(spec.get("gps_clock_at_video_start_s", 0.0))
    try:
        return float(json.loads(Path(card).read_text())["traversals"][traversal]["t0_clock_s"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(card, f"no traversals.{traversal}.t0_clock_s in the data card ({exc})") from exc


def frame_positions(frames: str | Path, gps: str | Path, *, clock_at_video_start_s: float, max_gap_s: float,
                    out: str | Path) -> None:
    """Latitude and longitude of every frame, interpolated from the GPS log (NaN in gaps)."""
    from placebench.data.gps import interpolate_positions, read_gps_log

    table = read_frame_table(frames)
    if len(table) == 0:
        raise InputError(frames, "traversal has no frames")
    log = read_gps_log(gps)
    positions = interpolate_positions(log, table.timestamp_s + clock_at_video_start_s, max_gap_s=max_gap_s)
    frame = pd.DataFrame(
        {
            "frame_index": table.frame_index,
            "timestamp_s": table.timestamp_s,
            "lat_deg": np.asarray(positions.lat_deg, dtype=np.float64),
            "lon_deg": np.asarray(positions.lon_deg, dtype=np.float64),
        }
    )
    meta = {"gps": str(gps), "max_gap_s": max_gap_s, "gps_counts": dict(log.counts),
            "frame_counts": dict(positions.counts)}
    write_table(frame, out, metadata=meta)


# -- cases ---------------------------------------------------------------------------------------


def build_case(bench: Benchmark, case: Case, *, out_db: str | Path, out_query: str | Path, out_gt: str | Path,
               out_soft: str | Path | None = None, **inputs: str | Path | None) -> None:
    """Materialise one case: database and query frames and the ground truth between them.

    ``inputs`` are the files the case's protocol asks for by name
    (:meth:`placebench.protocols.Protocol.inputs`: ``db_frames``, ``query_frames`` and, for a season
    pair, what the ground truth needs, such as ``db_positions``/``query_positions``, ``gt_file`` or
    ``db_images``/``query_images``); None values are left out. ``out_soft`` receives the soft
    ground truth (the hard one where the benchmark has no soft tolerance).
    """
    files = {name: path for name, path in inputs.items() if path is not None}
    data = bench.protocol(case.protocol).build(bench, case, files)
    write_case(data, db=out_db, query=out_query, gt=out_gt, soft=out_soft)


# -- adapters: the adapter job and its matches files (placebench.adapters.run) --------------------


def read_matches(path: str | Path) -> Matches:
    frame = pd.read_parquet(path)
    ranking = None
    if RANKING_COLUMN in frame.columns:
        ranking = np.stack(frame[RANKING_COLUMN].to_numpy()).astype(np.int64) if len(frame) else None
    try:
        return Matches(frame["matched_db_index"].to_numpy(np.int64), frame["score"].to_numpy(np.float64),
                       ranking=ranking)
    except ValueError as exc:
        raise InputError(path, f"not valid matches ({exc})") from exc


# -- evaluation ----------------------------------------------------------------------------------


def evaluate(gt: str | Path, *, runs: list[dict], labels: dict[str, str], out_metrics: str | Path,
             out_curves: str | Path, out_queries: str | Path | None = None, query: str | Path | None = None,
             soft: str | Path | None = None) -> None:
    """Metrics of every adapter and view on one case, their PR curves and (``out_queries``) the
    per-query outcomes that the report's intervals and paired tests resample.

    ``runs`` lists one dict per matches file: ``adapter``, ``label``, ``view`` and ``path``;
    ``labels`` (benchmark, protocol, pair) are copied into every row. With ``query`` (the case's
    query frames) the per-query outcomes also hold each query's conditions (:mod:`placebench.evaluation.conditions`).
    With ``soft`` (the case's soft ground truth) a match in it but not in ``gt`` is neither correct
    nor wrong (docs/metrics.md, "Soft ground truth"): the rows then count such matches
    (``n_soft_only``) and the per-query outcomes mark them (``soft_only``).
    """
    from placebench.evaluation.conditions import query_conditions
    from placebench.truth.groundtruth import read_ground_truth

    truth = read_ground_truth(gt)
    soft_truth = None if soft is None else read_ground_truth(soft)
    if soft_truth is not None and (soft_truth.n_db, soft_truth.n_query) != (truth.n_db, truth.n_query):
        raise InputError(soft, f"is {soft_truth.n_db} x {soft_truth.n_query}, the ground truth {gt} is "
                               f"{truth.n_db} x {truth.n_query}")
    conditions = {}
    if query is not None:
        images = read_frame_table(query).images
        if len(images) != truth.n_query:
            raise InputError(query, f"has {len(images)} frames, the ground truth {gt} has {truth.n_query} queries")
        conditions = query_conditions(images)
    rows, curves, per_query = [], [], []
    for run in runs:
        if read_table_metadata(run["path"]).get(NOT_RUN):
            continue
        found = read_matches(run["path"])
        if len(found) != truth.n_query:
            raise InputError(run["path"], f"has {len(found)} queries, the ground truth {gt} has {truth.n_query}")
        keys = {**labels, "adapter": run["adapter"], "label": run["label"], "view": run["view"]}
        result = metrics.outcomes(found, truth, soft=soft_truth)
        row = {**keys, **metrics.summarise_outcomes(result),
               "n_db_without_position": float(truth.counts.get("db_without_position", 0))}
        if soft_truth is not None:
            row["n_soft_only"] = float(np.count_nonzero(result.soft_only & result.known))
        rows.append(row)
        curve = metrics.pr_curve_of(result)
        curves.append(pd.DataFrame({**keys, "threshold": curve.threshold, "precision": curve.precision,
                                    "recall": curve.recall}))
        per_query.append(outcomes_frame(result, keys=keys).assign(**conditions))
    meta = {"ground_truth": truth.kind, "tolerance": truth.tolerance}
    if soft_truth is not None:
        meta["soft_tolerance"] = soft_truth.tolerance
    write_table(pd.DataFrame(rows), out_metrics, metadata=meta)
    write_table(pd.concat(curves, ignore_index=True) if curves else pd.DataFrame(), out_curves)
    if out_queries is not None:
        write_table(pd.concat(per_query, ignore_index=True) if per_query else pd.DataFrame(), out_queries)


OUTCOME_COLUMNS = ("known", "positive", "matched", "score", "correct", "has_reference", "within_d", "first_true_rank")


def outcomes_frame(found: metrics.Outcomes, *, keys: dict) -> pd.DataFrame:
    """Per-query outcomes as a table: ``keys`` on every row, ``query``, the outcome columns and ``depth``."""
    columns = {**keys, "query": np.arange(len(found), dtype=np.int64)}
    columns.update({name: getattr(found, name) for name in OUTCOME_COLUMNS})
    columns["depth"] = np.full(len(found), found.depth, np.int64)
    if found.soft_only is not None:
        columns[SOFT_ONLY] = found.soft_only
    return pd.DataFrame(columns)


#: The per-query outcomes' column marking soft-only matches (only with soft ground truth).
SOFT_ONLY = "soft_only"


def outcomes_of_frame(frame: pd.DataFrame) -> metrics.Outcomes:
    """Inverse of :func:`outcomes_frame` for the rows of one run, in query order."""
    frame = frame.sort_values("query", kind="stable")
    soft_only = frame[SOFT_ONLY].to_numpy(bool) if SOFT_ONLY in frame.columns else None
    return metrics.Outcomes(**{name: frame[name].to_numpy() for name in OUTCOME_COLUMNS},
                            depth=int(frame["depth"].iloc[0]) if len(frame) else 1, soft_only=soft_only)


def collect(parts: list[str | Path], *, out_parquet: str | Path, out_csv: str | Path | None = None) -> None:
    """Concatenate per-case tables in a fixed order (sorted by their key columns); CSV too with ``out_csv``."""
    frames = []
    for path in parts:
        try:
            frames.append(pd.read_parquet(path))
        except (OSError, pa.ArrowException) as exc:
            raise InputError(path, f"not a readable table ({exc})") from exc
    table = pd.concat(frames, ignore_index=True)
    keys = [c for c in ("benchmark", "protocol", "pair", "adapter", "view", "threshold", "query")
            if c in table.columns]
    table = table.sort_values(keys, kind="stable").reset_index(drop=True)
    write_table(table, out_parquet)
    if out_csv is not None:
        with atomic_path(out_csv) as tmp:
            table.to_csv(tmp, index=False, float_format="%.6g")


# -- loop closure --------------------------------------------------------------------------------


def loop_closure(bench: Benchmark, sequence: str, adapter_spec: str, *, frames: list[str | Path],
                 positions: list[str | Path] = (), model: str | Path | None = None, out_metrics: str | Path,
                 out_figure: str | Path) -> None:
    """Self-similarity picture of a sequence of traversals and loop-closure metrics.

    ``frames`` (and, for ground truth by position, ``positions``) list the sequence's traversals in
    order; the frames are those of the input the adapter declares. An adapter that fits is given
    ``model``, the folder its fit job wrote (:mod:`placebench.adapters.fit`), before it describes.
    """
    from placebench.evaluation.loops import loop_closure_proposals, loop_ground_truth, self_similarity_figure

    from placebench.adapters.validation import AdapterError, check_distance_matrix, guard, read_only

    adapter = make_adapter(adapter_spec)
    if adapter.fits:
        if model is None:
            raise AdapterError(f"adapter {adapter_spec!r} must be fitted before it closes loops: give the model its "
                               "fit job wrote (the benchmark definition's training data)")
        from placebench.adapters.fit import load_model

        load_model(adapter, model, describer=adapter_spec)
    tables = [read_frame_table(path) for path in frames]
    images = read_only(np.concatenate([t.images for t in tables]))
    with guard(adapter_spec, case=f"{bench.name}/loops/{sequence}"):
        features = read_only(adapter.describe(images))
        distances = check_distance_matrix(adapter.compare(features, features, n_db=len(images)), n_db=len(images),
                                          n_query=len(images))
    exclusion = int(bench.loop_closure["exclusion_frames"])
    self_similarity_figure(distances, path=out_figure, title=f"{sequence}: {adapter.label} self-similarity")
    row = {"benchmark": bench.name, "sequence": sequence, "adapter": output_name(adapter_spec),
           "label": display_label(adapter_spec), "exclusion_frames": exclusion, "n_frames": len(images)}
    place = bench.truth.loop_places(tables, positions)
    if place is not None:
        xy, radius = place
        truth = loop_ground_truth(xy, radius_m=radius, exclusion_frames=exclusion)
        curve = metrics.pr_curve(loop_closure_proposals(distances, exclusion_frames=exclusion), truth)
        row.update({"frames_with_revisit": curve.n_positive, "auc_pr": metrics.auc_pr(curve),
                    "recall_at_100_precision": metrics.recall_at_full_precision(curve),
                    "f1_max": metrics.f1_max(curve)})
    write_table(pd.DataFrame([row]), out_metrics)
# -- datasets, tables, report and bundle --------------------------------------------------------


def _dataset_missing(dataset: str, data: dict[str, str | None], *, generated: dict[str, str]) -> str | None:
    """Why dataset ``dataset`` cannot be used (not configured, its folder absent); None if it can.
    A dataset in ``generated`` is produced by the workflow itself and is always available."""
    if dataset in generated:
        return None
    folder = data.get(dataset)
    if not folder:
        return f"is not configured (set data.{dataset} in the config)"
    if not Path(folder).is_dir():
        return f"has no folder {folder} (it does not exist)"
    return None


def dataset_available(bench: Benchmark, data: dict[str, str | None], *, generated: dict[str, str]) -> str | None:
    """None if ``bench``'s dataset can be used, else a one-line reason to skip it."""
    missing = _dataset_missing(bench.dataset, data, generated=generated)
    return None if missing is None else f"dataset {bench.dataset!r} {missing}"


def training_dataset_available(bench: Benchmark, data: dict[str, str | None], *,
                               generated: dict[str, str]) -> str | None:
    """None if the dataset ``bench``'s training traversals come from (``training.dataset``) can be
    used, else a one-line reason to skip the benchmark."""
    dataset = bench.training["dataset"]
    missing = _dataset_missing(dataset, data, generated=generated)
    return None if missing is None else f"its training data comes from dataset {dataset!r}, which {missing}"


def generate_embedded(out_dir: str | Path, *, seed: int, duration_s: float | None = None, workers: int = 1,
                      training: bool = False) -> None:
    """Render the embedded default dataset into ``out_dir`` (``workers`` processes side by side),
    or with ``training`` its training traversal (placebench.embedded.synth.TRAINING)."""
    from placebench.embedded.synth import generate_embedded_dataset

    options = {} if duration_s is None else {"duration_s": duration_s}
    generate_embedded_dataset(out_dir, seed=seed, workers=workers, training=training, **options)


def traversal_positions(traversal: str, spec: dict, *, frames: str, gps: str, card: str | None, max_gap_s: float,
                        out: str) -> None:
    """Frame positions of one traversal, its video clock taken from the definition or the data card."""
    clock = video_clock(traversal, spec, card=card)
    frame_positions(frames, gps, clock_at_video_start_s=clock, max_gap_s=max_gap_s, out=out)


def adapter_label(spec: str) -> str:
    return display_label(spec)


def collect_tables(metrics: list[str | Path], curves: list[str | Path], queries: list[str | Path], *,
                   out_metrics: str | Path, out_metrics_csv: str | Path, out_curves: str | Path,
                   out_curves_csv: str | Path, out_queries: str | Path) -> None:
    """The benchmark's metrics and curves tables, each as Parquet and CSV, and its per-query outcomes (Parquet)."""
    collect(metrics, out_parquet=out_metrics, out_csv=out_metrics_csv)
    collect(curves, out_parquet=out_curves, out_csv=out_curves_csv)
    collect(queries, out_parquet=out_queries)


def make_report(bench: Benchmark, *, metrics: str, curves: str, queries: str, frames: list[str], out_dir: str | Path,
                loops: list[str] = (), route_logs: dict[str, str] | None = None,
                route_counts: str | None = None, models: list[str] = ()) -> None:
    """Render the benchmark's report with its provenance; with ``route_logs``, its route map section
    shows ``route_map.png`` of ``out_dir`` and the counts table ``route_counts``
    (:func:`draw_route_map`); ``models``: the folders of the fit jobs of its learned components."""
    from placebench.evaluation.stats import BootstrapSettings
    from placebench.provenance import git_commit, package_versions
    from placebench.reporting.report import render_report

    from placebench.reporting.paper import read_models

    inputs, source_fps = {}, {}
    for path in frames:
        table = read_frame_table(path)
        sources = sorted(set(table.source_sha256))
        digest = sources[0] if len(sources) == 1 else f"{len(sources)} files, first {sources[0]}"
        inputs[str(table.recipe.get("source", path))] = digest
        source_fps.update({name: table.recipe["source_fps"] for name, spec in bench.traversals.items()
                           if table.recipe.get("source_fps") and _is_source(table.recipe.get("source"), spec)})
    provenance = {
        "benchmark": bench.name,
        "definition": str(bench.source),
        "adapters": {output_name(spec): make_adapter(spec).parameters() for spec in bench.adapters},
        "frames": bench.frames,
        "ground_truth": bench.ground_truth,
        "protocols": bench.protocols,
        "statistics": dataclasses.asdict(BootstrapSettings(**bench.statistics)),
        "inputs": inputs,
        "packages": package_versions(),
        "git_commit": git_commit(),
    }
    extra = []
    if route_logs:
        from placebench.reporting.report import Section

        counts = pd.read_parquet(route_counts)
        extra.append(Section(
            "Route map", "The GPS logs overlaid; tracks are broken where a log has a gap over 60 s (tunnels, outages). "
            "Every defect of each log is counted below and none invents a position (docs/gps.md).",
            table=counts, figure="route_map.png", caption=f"GPS tracks of {', '.join(route_logs)} (latitude against "
                                                          "longitude, WGS84 degrees)."))
        for name, path in route_logs.items():
            provenance["inputs"][str(path)] = sha256_file(path)
    loop_table = pd.concat([pd.read_parquet(p) for p in loops], ignore_index=True) if loops else None
    render_report(bench, pd.read_parquet(metrics), pd.read_parquet(curves), provenance=provenance, out_dir=out_dir,
                  loops=loop_table, extra_sections=extra, queries=pd.read_parquet(queries),
                  models=read_models(models), source_fps=source_fps)


def _is_source(source: str | None, traversal: dict) -> bool:
    """True when a frame table's recipe ``source`` is the traversal's video (its path ends with the
    definition's relative path)."""
    if not source or "video" not in traversal:
        return False
    tail = Path(traversal["video"]).parts
    return Path(source).parts[-len(tail):] == tail


def draw_route_map(bench: Benchmark, logs: dict[str, str], *, out_figure: str | Path, out_counts: str | Path) -> None:
    """The benchmark's route map (PNG) and the counts of each GPS log's defects (Parquet)."""
    from placebench.reporting.routemap import route_map

    counts = route_map(logs, out_figure=out_figure, title=f"{bench.title}: GPS logs")
    write_table(counts, out_counts)


def export_run(bench: Benchmark, *, project: str | Path = ".", reports: str | Path = "reports",
               out: str | Path) -> None:
    """Write the results bundle of ``bench``'s run in the workflow folder ``project`` into ``out``
    (from its collected tables, cases, frame tables and the report's provenance)."""
    import json

    from placebench.errors import InputError
    from placebench.reporting.bundle import export_bundle
    from placebench.reporting.pairmatrix import pair_matrices

    project = Path(project)
    reports = project / reports
    tables = project / "results" / "tables" / bench.name
    provenance_path = reports / bench.name / "provenance.json"
    for path in (tables / "metrics.parquet", tables / "curves.parquet", tables / "queries.parquet", provenance_path):
        if not path.is_file():
            raise InputError(path, f"is missing: run the workflow for benchmark {bench.name!r} first")
    frames = {t: str(project / "results" / "frames" / bench.name / t / f"{bench.sample_rate(t)}.parquet")
              for t in bench.traversals if bench.sample_rate(t)}
    frames = {t: p for t, p in frames.items() if Path(p).is_file()}
    cases = {(c.protocol, c.pair): str(project / "results" / "cases" / bench.name / c.protocol / c.pair)
             for c in bench.cases()}
    costs_path = project / "results" / "costs" / f"{bench.name}.json"
    costs = json.loads(costs_path.read_text()) if costs_path.is_file() else None
    loops = [{"sequence": sequence, "adapter": output_name(spec), "label": display_label(spec),
              "path": str(reports / bench.name / "loops" / f"{sequence}-{output_name(spec)}.png")}
             for sequence in bench.loop_sequences() for spec in bench.loop_closure["adapters"]]
    route = reports / bench.name / "route_map.png"
    pairs = [{key: item[key] for key in ("protocol", "pair", "describer", "label", "path")}
             for item in pair_matrices(bench, reports=reports)]
    figures = {"distance_matrices": [f for f in loops if Path(f["path"]).is_file()],
               "pair_matrices": [f for f in pairs if Path(f["path"]).is_file()],
               "route_map": str(route) if bench.route_map and route.is_file() else None}
    export_bundle(bench, metrics=tables / "metrics.parquet", curves=tables / "curves.parquet",
                  queries=tables / "queries.parquet", frames=frames, cases=cases,
                  provenance=json.loads(provenance_path.read_text()), out=out, costs=costs, figures=figures)
