# Configuration, benchmark definitions and the helper functions the rules use.
import re
import sys
from pathlib import Path
from types import SimpleNamespace

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from placebench.benchmark import load_benchmark, present_traversals, rate_token
from placebench.pairmatrix import pair_matrices
from placebench.registry import display_label, output_name
from placebench.pipeline import build_case, evaluate, extract_traversal, loop_closure, run_adapter
from placebench.workflow import (
    adapter_label, collect_tables, dataset_available, draw_route_map, export_run, generate_embedded, make_report,
    traversal_positions,
)
from placebench.costs import measure_costs
from placebench.site import build_site


validate(config, schema="../schemas/config.schema.yaml")

EMBEDDED_DIR = config["data"].get("embedded") or "resources/embedded"
REPORTS = config.get("reports", "reports")

BENCHMARKS = {}
SKIPPED = {}
for definition in config["benchmarks"]:
    bench = load_benchmark(definition)
    reason = dataset_available(bench, config["data"], generated={"embedded": EMBEDDED_DIR})
    if reason:
        if workflow.is_main_process:
            print(f"placebench: skipping benchmark {bench.name!r}: {reason}", file=sys.stderr)
        SKIPPED[bench.name] = reason
        continue
    bench, absent = present_traversals(bench, config["data"][bench.dataset])
    for traversal in absent:
        if workflow.is_main_process:
            print(f"placebench: benchmark {bench.name!r}: optional traversal {traversal!r} is absent, skipped",
                  file=sys.stderr)
    BENCHMARKS[bench.name] = bench


if not BENCHMARKS:
    raise WorkflowError(
        "placebench: no benchmark can run; "
        + "; ".join(f"{name}: {reason}" for name, reason in SKIPPED.items())
    )


def _alternatives(names):
    return "|".join(re.escape(n) for n in sorted(set(names))) or "(?!)"


wildcard_constraints:
    benchmark=_alternatives(BENCHMARKS),
    protocol=_alternatives(p for b in BENCHMARKS.values() for p in b.protocols),
    pair=_alternatives(c.pair for b in BENCHMARKS.values() for c in b.cases()),
    adapter=_alternatives(
        [a for b in BENCHMARKS.values() for a in b.adapter_outputs]
        + [output_name(a) for b in BENCHMARKS.values() if b.loop_closure for a in b.loop_closure["adapters"]]
    ),
    traversal=_alternatives(t for b in BENCHMARKS.values() for t in b.traversals),
    rate=r"[0-9.]+fps|native",
    view=_alternatives(v for b in BENCHMARKS.values() for v in b.view_names()),
    sequence=_alternatives(s for b in BENCHMARKS.values() for s in b.loop_sequences()),


def data_dir(bench):
    return Path(config["data"][bench.dataset])


def all_reports():
    return expand(f"{REPORTS}/{{benchmark}}/report.{{ext}}", benchmark=sorted(BENCHMARKS), ext=["md", "html"])


def bundle_inputs(wildcards):
    """What a benchmark's bundle is made from: its tables, the report's provenance, frames and cases."""
    bench = BENCHMARKS[wildcards.benchmark]
    inputs = report_inputs(wildcards)
    return {
        "tables": [inputs["metrics"], inputs["curves"], inputs["queries"]],
        "provenance": f"{REPORTS}/{bench.name}/provenance.json",
        "frames": [f"results/frames/{bench.name}/{t}/{bench.sample_rate(t)}.parquet"
                   for t in bench.traversals if bench.sample_rate(t)],
        "cases": [f"results/cases/{bench.name}/{c.protocol}/{c.pair}/{part}.parquet"
                  for c in bench.cases() for part in ("db", "query", "gt")],
        "costs": f"results/costs/{bench.name}.json",
        "figures": loop_figures(bench) + inputs["route_map"] + [m["path"] for m in pair_matrices(bench, reports=REPORTS)],
    }


def cost_runs(wildcards):
    """Per adapter of the benchmark, on the ranked protocol's cases: the benchmark files of its
    match and tile jobs, the cases' query frame tables and, for an adapter with a describe stage,
    its describe jobs' benchmark files, the frame tables they described with the windows each
    wrote, and the query side's full-window features (placebench.costs)."""
    bench = BENCHMARKS[wildcards.benchmark]
    protocol = bench.ranked_protocol()
    width = bench.frames["width"]
    runs = {}
    for name, spec in zip(bench.adapter_outputs, bench.adapters):
        jobs, queries = [], []
        describe = {"jobs": [], "frames": [], "features": None} if adapter_is_tiled(spec) else None
        for case in bench.cases():
            if case.protocol != protocol:
                continue
            job = SimpleNamespace(benchmark=bench.name, protocol=protocol, pair=case.pair, adapter=name)
            jobs.append(f"logs/benchmarks/matches/{bench.name}/{protocol}/{case.pair}/{name}.tsv")
            jobs += [tile.replace("results/tiles/", "logs/benchmarks/tiles/", 1).removesuffix(".npy") + ".tsv"
                     for tile in adapter_inputs(job).get("tiles", [])]
            queries.append(f"{case_dir(job)}/query.parquet")
            if describe is not None:
                describer = describer_name(spec)
                for side in ("db", "query"):
                    describe["jobs"].append(
                        f"logs/benchmarks/features/{bench.name}/{protocol}/{case.pair}/{side}/{describer}.tsv")
                    describe["frames"].append(
                        (f"{case_dir(job)}/{side}.parquet",
                         len(side_windows(side, views=bench.views_of(protocol), width=width))))
                describe["features"] = f"{features_dir(job)}/query/{describer}"
        runs[name] = {"jobs": jobs, "queries": queries, "describe": describe}
    return runs


def ranked_view_count(wildcards):
    """How many views every match job of the ranked protocol computes."""
    bench = BENCHMARKS[wildcards.benchmark]
    return len(bench.view_names(bench.ranked_protocol()))


def cost_inputs(wildcards):
    inputs = []
    for run in cost_runs(wildcards).values():
        inputs += [*run["jobs"], *run["queries"]]
        if run["describe"] is not None:
            inputs += [*run["describe"]["jobs"], run["describe"]["features"]]
    return inputs


def traversal_source(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    spec = bench.traversals[wildcards.traversal]
    return str(data_dir(bench) / (spec.get("video") or spec["images"]))


def positions_inputs(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    spec = bench.traversals[wildcards.traversal]
    inputs = {
        "frames": f"results/frames/{bench.name}/{wildcards.traversal}/{wildcards.rate}.parquet",
        "gps": str(data_dir(bench) / spec["gps"]),
    }
    if "gps_clock_card" in spec:
        inputs["card"] = str(data_dir(bench) / spec["gps_clock_card"])
    return inputs


def traversal_spec(wildcards):
    return BENCHMARKS[wildcards.benchmark].traversals[wildcards.traversal]


def gps_max_gap(wildcards):
    return BENCHMARKS[wildcards.benchmark].ground_truth["max_gap_s"]


def case_inputs(wildcards):
    """The files the case's protocol builds it from (placebench.protocols), by input name."""
    bench = BENCHMARKS[wildcards.benchmark]
    case = bench.case(wildcards.protocol, wildcards.pair)
    return bench.protocol(case.protocol).inputs(
        bench, case, data_dir=data_dir(bench),
        frames=lambda traversal: f"results/frames/{bench.name}/{traversal}/{case.rate}.parquet",
        positions=lambda traversal: f"results/positions/{bench.name}/{traversal}/{case.rate}.parquet")


def evaluate_inputs(wildcards):
    """A case's ground truth, queries and matches, and its soft ground truth where the benchmark has one."""
    bench = BENCHMARKS[wildcards.benchmark]
    case = f"results/cases/{bench.name}/{wildcards.protocol}/{wildcards.pair}"
    inputs = {"gt": f"{case}/gt.parquet", "query": f"{case}/query.parquet", "matches": case_matches(wildcards)}
    if bench.has_soft_truth:
        inputs["soft"] = f"{case}/soft.parquet"
    return inputs


def adapter_spec(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    return dict(zip(bench.adapter_outputs, bench.adapters))[wildcards.adapter]


def case_name(wildcards):
    return f"{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}"


def benchmark_parts(wildcards, kind):
    bench = BENCHMARKS[wildcards.benchmark]
    return [f"results/metrics/{bench.name}/{case.protocol}/{case.pair}.{kind}.parquet" for case in bench.cases()]


def metric_parts(wildcards):
    return benchmark_parts(wildcards, "metrics")


def curve_parts(wildcards):
    return benchmark_parts(wildcards, "curves")


def query_parts(wildcards):
    return benchmark_parts(wildcards, "queries")


def case_runs(wildcards):
    """One entry per matches file of a case: every adapter of the benchmark on every view of its protocol."""
    bench = BENCHMARKS[wildcards.benchmark]
    base = f"results/matches/{bench.name}/{wildcards.protocol}/{wildcards.pair}"
    return [
        {"adapter": output_name(spec), "label": adapter_label(spec), "view": view,
         "path": f"{base}/{output_name(spec)}/{view}.parquet"}
        for spec in bench.adapters
        for view in bench.view_names(wildcards.protocol)
    ]


def case_matches(wildcards):
    return [run["path"] for run in case_runs(wildcards)]


def case_labels(wildcards):
    return {"benchmark": wildcards.benchmark, "protocol": wildcards.protocol, "pair": wildcards.pair}


def report_inputs(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    frames = [
        f"results/frames/{bench.name}/{traversal}/{rate}.parquet"
        for traversal in bench.traversals
        for rate in bench.frame_rates(traversal)
    ]
    return {
        "metrics": f"results/tables/{bench.name}/metrics.parquet",
        "curves": f"results/tables/{bench.name}/curves.parquet",
        "queries": f"results/tables/{bench.name}/queries.parquet",
        "frames": frames,
        "loops": loop_targets(bench),
        "route_logs": list(route_logs(bench).values()),
        "route_map": [f"{REPORTS}/{bench.name}/route_map.{ext}" for ext in ("png", "parquet")] if route_logs(bench) else [],
    }


def route_logs(bench):
    """The route map's logs, name -> path, or none when the map's dataset is not configured."""
    spec = bench.route_map
    folder = config["data"].get(spec["dataset"]) if spec else None
    if not folder or not Path(folder).is_dir():
        return {}
    return {name: str(Path(folder) / file) for name, file in spec["logs"].items()}


def report_route_logs(wildcards):
    return route_logs(BENCHMARKS[wildcards.benchmark])


def loop_targets(bench):
    return [
        f"results/loops/{bench.name}/{sequence}/{output_name(spec)}.parquet"
        for sequence in bench.loop_sequences()
        for spec in bench.loop_closure["adapters"]
    ]


def pair_matrix_title(wildcards):
    return f"{wildcards.pair}, {display_label(describer_of(wildcards))}"


def loop_figures(bench):
    return [
        f"{REPORTS}/{bench.name}/loops/{sequence}-{output_name(spec)}.png"
        for sequence in bench.loop_sequences()
        for spec in bench.loop_closure["adapters"]
    ]


def loop_inputs(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    rate = rate_token(bench.frames["fps"])
    traversals = bench.loop_sequences()[wildcards.sequence]
    inputs = {"frames": [f"results/frames/{bench.name}/{t}/{rate}.parquet" for t in traversals]}
    if bench.truth.positions:
        inputs["positions"] = [f"results/positions/{bench.name}/{t}/{rate}.parquet" for t in traversals]
    return inputs


def loop_adapter_spec(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    return {output_name(spec): spec for spec in bench.loop_closure["adapters"]}[wildcards.adapter]
