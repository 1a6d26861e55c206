"""Glue between the Snakemake rules and the library: dataset checks, the embedded dataset,
the collected tables and the report with its provenance."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from placebench.benchmark import Benchmark
from placebench.frametable import read_frame_table, sha256_file
from placebench.pipeline import collect, frame_positions, video_clock
from placebench.provenance import git_commit, package_versions
from placebench.registry import display_label, make_adapter, output_name
from placebench.stats import BootstrapSettings


def dataset_available(bench: Benchmark, data: dict[str, str | None], *, generated: dict[str, str]) -> str | None:
    """None if ``bench``'s dataset can be used, else a one-line reason to skip it.

    A dataset in ``generated`` is produced by the workflow itself and is always available.
    """
    if bench.dataset in generated:
        return None
    folder = data.get(bench.dataset)
    if not folder:
        return f"dataset {bench.dataset!r} is not configured (set data.{bench.dataset} in the config)"
    if not Path(folder).is_dir():
        return f"dataset folder {folder} for {bench.dataset!r} does not exist"
    return None


def generate_embedded(out_dir: str | Path, *, seed: int, duration_s: float | None = None) -> None:
    """Render the embedded default dataset into ``out_dir``."""
    from placebench.synth import generate_embedded_dataset

    options = {} if duration_s is None else {"duration_s": duration_s}
    generate_embedded_dataset(out_dir, seed=seed, **options)


def traversal_positions(traversal: str, spec: dict, *, frames: str, gps: str, card: str | None, max_gap_s: float,
                        out: str) -> None:
    """Frame positions of one traversal, its video clock taken from the definition or the data card."""
    clock = video_clock(traversal, spec, card=card)
    frame_positions(frames, gps, clock_at_video_start_s=clock, max_gap_s=max_gap_s, out=out)


def adapter_label(spec: str) -> str:
    return display_label(spec)


def collect_tables(metrics: list[str], curves: list[str], queries: list[str], *, out) -> None:
    """The benchmark's metrics and curves tables, each as Parquet and CSV, and its per-query outcomes (Parquet)."""
    collect(metrics, out_parquet=out.metrics, out_csv=out.metrics_csv)
    collect(curves, out_parquet=out.curves, out_csv=out.curves_csv)
    collect(queries, out_parquet=out.queries)


def make_report(bench: Benchmark, *, metrics: str, curves: str, queries: str, frames: list[str], out_dir: str | Path,
                loops: list[str] = (), route_logs: dict[str, str] | None = None,
                route_counts: str | None = None) -> None:
    """Render the benchmark's report with its provenance; with ``route_logs``, its route map section
    shows ``route_map.png`` of ``out_dir`` and the counts table ``route_counts``
    (:func:`draw_route_map`)."""
    from placebench.report import render_report

    inputs = {}
    for path in frames:
        table = read_frame_table(path)
        sources = sorted(set(table.source_sha256))
        digest = sources[0] if len(sources) == 1 else f"{len(sources)} files, first {sources[0]}"
        inputs[str(table.recipe.get("source", path))] = digest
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
        from placebench.report import Section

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
                  loops=loop_table, extra_sections=extra, queries=pd.read_parquet(queries))


def draw_route_map(bench: Benchmark, logs: dict[str, str], *, out_figure: str | Path, out_counts: str | Path) -> None:
    """The benchmark's route map (PNG) and the counts of each GPS log's defects (Parquet)."""
    from placebench.pipeline import write_table
    from placebench.routemap import route_map

    counts = route_map(logs, out_figure=out_figure, title=f"{bench.title}: GPS logs")
    write_table(counts, out_counts)


def export_run(bench: Benchmark, *, project: str | Path = ".", reports: str | Path = "reports",
               out: str | Path) -> None:
    """Write the results bundle of ``bench``'s run in the workflow folder ``project`` into ``out``
    (from its collected tables, cases, frame tables and the report's provenance)."""
    import json

    from placebench.bundle import export_bundle
    from placebench.errors import InputError
    from placebench.pairmatrix import pair_matrices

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
