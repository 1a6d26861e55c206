# Tiles: the quadratic work of an adapter on a case, a block of database frames against a block
# of query frames per job (placebench.tiles), compared from the features the describe jobs wrote
# once per case side, column window and describer (placebench.features; seq(hog) reads hog's).
# The tile plan of a case is a checkpoint: how many tiles there are is known only once the
# case's frame tables exist.
import shlex
import sys
from functools import cache

from placebench.features import describer_name, describer_spec, feature_file, side_windows
from placebench.registry import make_adapter, output_name
from placebench.tiles import is_tiled, read_tile_plan, tile_files, view_argument

# Tile jobs are shell commands of this Python: they start faster than run: jobs.
TILES_CLI = f"{shlex.quote(sys.executable)} -m placebench.tiles"
PLACEBENCH_CLI = f"{shlex.quote(sys.executable)} -m placebench.cli"

TILE_SIZE = config.get("tiles", {}).get("size", 4096)


wildcard_constraints:
    row=r"\d+",
    col=r"\d+",
    side="db|query",
    describer=_alternatives(describer_name(a) for b in BENCHMARKS.values() for a in b.adapters),


def case_dir(wildcards):
    return f"results/cases/{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}"


@cache
def adapter_is_tiled(spec):
    return is_tiled(make_adapter(spec))


def tile_plan_of(wildcards):
    """The case's tile plan file (a checkpoint's output: asking for it waits for the checkpoint)."""
    return checkpoints.tile_plan.get(
        benchmark=wildcards.benchmark, protocol=wildcards.protocol, pair=wildcards.pair
    ).output[0]


def features_dir(wildcards):
    return f"results/features/{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}"


def frame_width(wildcards):
    return BENCHMARKS[wildcards.benchmark].frames["width"]


def case_features(wildcards):
    """The features folders (database side, query side) the adapter's tiles of a case read."""
    describer = describer_name(adapter_spec(wildcards))
    return [f"{features_dir(wildcards)}/{side}/{describer}" for side in ("db", "query")]


def describe_outputs(wildcards):
    """window -> features file of every window the views see of the side."""
    bench = BENCHMARKS[wildcards.benchmark]
    return {window: feature_file(features_dir(wildcards), side=wildcards.side, describer=wildcards.describer,
                                 window=window)
            for window in side_windows(wildcards.side, views=bench.views_of(wildcards.protocol),
                                       width=bench.frames["width"])}


def describe_arguments(wildcards):
    return " ".join(f"--window {window} --out {shlex.quote(out)}" for window, out in describe_outputs(wildcards).items())


def tile_view_arguments(wildcards):
    """The tile job's views, in the order of the matches' views: ``--view NAME:DBWINDOW:QUERYWINDOW`` each."""
    bench = BENCHMARKS[wildcards.benchmark]
    return " ".join(f"--view {shlex.quote(view_argument(view))}" for view in bench.views_of(wildcards.protocol))


def describer_of(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    specs = {describer_name(spec): describer_spec(spec) for spec in bench.adapters}
    return specs[wildcards.describer]


def adapter_inputs(wildcards):
    """The case; for a tiled adapter also its tile plan and, when the case has more than one tile,
    every tile, else the case's features (a case of one tile is computed by the match job itself)."""
    inputs = {"db": f"{case_dir(wildcards)}/db.parquet", "query": f"{case_dir(wildcards)}/query.parquet"}
    if not adapter_is_tiled(adapter_spec(wildcards)):
        return inputs
    inputs["plan"] = tile_plan_of(wildcards)
    plan = read_tile_plan(inputs["plan"])
    if len(plan.tiles) > 1:
        tiles_dir = f"results/tiles/{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}/{wildcards.adapter}"
        inputs["tiles"] = list(tile_files(tiles_dir, plan).values())
    else:
        inputs["features"] = case_features(wildcards)
    return inputs


def adapter_features_dir(wildcards):
    """The case's features folder where the match job computes its one tile from features, else None."""
    if not adapter_is_tiled(adapter_spec(wildcards)):
        return None
    return features_dir(wildcards)


rule describe:
    input:
        frames="results/cases/{benchmark}/{protocol}/{pair}/{side}.parquet",
    output:
        directory("results/features/{benchmark}/{protocol}/{pair}/{side}/{describer}"),
    params:
        spec=describer_of,
        windows=describe_arguments,
    threads: 2
    resources:
        mem_mb=2000,
        runtime=30,
    log:
        "logs/features/{benchmark}/{protocol}/{pair}/{side}/{describer}.log",
    benchmark:
        "logs/benchmarks/features/{benchmark}/{protocol}/{pair}/{side}/{describer}.tsv"
    shell:
        "{PLACEBENCH_CLI} describe {params.spec:q} {input.frames:q} {params.windows} > {log:q} 2>&1"


checkpoint tile_plan:
    input:
        db="results/cases/{benchmark}/{protocol}/{pair}/db.parquet",
        query="results/cases/{benchmark}/{protocol}/{pair}/query.parquet",
    output:
        "results/tiles/{benchmark}/{protocol}/{pair}/plan.json",
    params:
        size=TILE_SIZE,
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    log:
        "logs/tiles/{benchmark}/{protocol}/{pair}/plan.log",
    shell:
        "{TILES_CLI} plan {input.db:q} {input.query:q} --size {params.size} --out {output:q} > {log:q} 2>&1"


rule tile:
    input:
        plan="results/tiles/{benchmark}/{protocol}/{pair}/plan.json",
        features=case_features,
    output:
        temp("results/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.npy"),
    params:
        spec=adapter_spec,
        features=features_dir,
        width=frame_width,
        views=tile_view_arguments,
    threads: 2
    resources:
        mem_mb=2000,
        runtime=30,
    log:
        "logs/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.log",
    benchmark:
        "logs/benchmarks/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.tsv"
    shell:
        "{TILES_CLI} tile {params.spec:q} {input.plan:q} --features {params.features:q} --width {params.width}"
        " --row {wildcards.row} --col {wildcards.col} {params.views} --out {output:q}"
        " --case {wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair} > {log:q} 2>&1"
