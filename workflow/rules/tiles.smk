# Tiles: the quadratic work of an adapter on a case, a block of database frames against a block
# of query frames per job (placebench.tiles), compared from the features the describe jobs wrote
# once per traversal, frame rate, column window and describer (placebench.features; seq(hog)
# reads hog's; each case side takes its frames' rows). An adapter that declares a fit stage is
# fitted once per benchmark on its training data (placebench.fit) before it describes.
# The tile plan of a case is a checkpoint: how many tiles there are is known only once the
# case's frame tables exist.
import shlex
import sys
from functools import cache
from types import SimpleNamespace

from placebench.features import describer_name, describer_spec, side_windows
from placebench.registry import make_adapter, output_name
from placebench.tiles import is_tiled, read_tile_plan, tile_files

# Tile jobs are shell commands of this Python: they start faster than run: jobs.
TILES_CLI = f"{shlex.quote(sys.executable)} -m placebench.tiles"
PLACEBENCH_CLI = f"{shlex.quote(sys.executable)} -m placebench.cli"

TILE_SIZE = config.get("tiles", {}).get("size", 4096)


wildcard_constraints:
    row=r"\d+",
    col=r"\d+",
    side="db|query",
    describer=_alternatives(describer_name(a) for b in BENCHMARKS.values() for a in b.adapters),
    training=_alternatives(b.training["name"] for b in BENCHMARKS.values() if b.training),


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


def traversal_features(benchmark, traversal, rate, describer):
    """The folder of a describer's features of one traversal at one frame rate."""
    return f"results/features/{benchmark}/{traversal}/{rate}/{describer}"


def frame_width(wildcards):
    return BENCHMARKS[wildcards.benchmark].frames["width"]


def case_features(wildcards):
    """The features folders (database traversal, query traversal) the adapter's tiles of a case read."""
    case = BENCHMARKS[wildcards.benchmark].case(wildcards.protocol, wildcards.pair)
    describer = describer_name(adapter_spec(wildcards))
    return [traversal_features(wildcards.benchmark, traversal, case.rate, describer)
            for traversal in (case.db_traversal, case.query_traversal)]


def case_sides(wildcards):
    """The frame tables of a case's database and query sides."""
    return [f"{case_dir(wildcards)}/{side}.parquet" for side in ("db", "query")]


def traversal_sides(bench, traversal, rate):
    """(case side's frame table, the windows its views see) of every case side that holds frames
    of ``traversal`` at ``rate``."""
    width = bench.frames["width"]
    found = []
    for case in bench.cases():
        for side, name in (("db", case.db_traversal), ("query", case.query_traversal)):
            if name == traversal and case.rate == rate:
                folder = case_dir(SimpleNamespace(benchmark=bench.name, protocol=case.protocol, pair=case.pair))
                found.append((f"{folder}/{side}.parquet", side_windows(side, views=VIEWS, width=width)))
    return found


def described_sides(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    return [side for side, _ in traversal_sides(bench, wildcards.traversal, wildcards.rate)]


def describe_arguments(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    sides = " ".join(f"--side {shlex.quote(side)} {','.join(windows)}"
                     for side, windows in traversal_sides(bench, wildcards.traversal, wildcards.rate))
    return f"{sides} --columns-of {bench.frames['width']}"


def describer_of(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    specs = {describer_name(spec): describer_spec(spec) for spec in bench.adapters}
    return specs[wildcards.describer]


@cache
def describer_fits(spec):
    return make_adapter(spec).fits


@cache
def input_frames(benchmark, traversal, rate, spec):
    """The frame table of a traversal at ``rate`` in the input the adapter ``spec`` declares: the
    benchmark's frames, or ``<rate>-<input>.parquet`` (placebench.adapters.Input)."""
    bench = BENCHMARKS[benchmark]
    name = make_adapter(spec).input.name((bench.frames["width"], bench.frames["height"]))
    return f"results/frames/{benchmark}/{traversal}/{rate}{'' if name is None else '-' + name}.parquet"


def fitted_model(benchmark, describer):
    """The folder of a describer's model, fitted on the benchmark's training data."""
    return f"results/models/{benchmark}/{BENCHMARKS[benchmark].training['name']}/{describer}"


def describe_inputs(wildcards):
    """A traversal's frames, the case sides that select them and, for an adapter that fits, its model."""
    inputs = {"frames": input_frames(wildcards.benchmark, wildcards.traversal, wildcards.rate, describer_of(wildcards)),
              "sides": described_sides(wildcards)}
    if describer_fits(describer_of(wildcards)):
        inputs["model"] = fitted_model(wildcards.benchmark, wildcards.describer)
    return inputs


def model_argument(wildcards, input):
    return f"--model {shlex.quote(input.model)}" if "model" in input.keys() else ""


def training_frames(wildcards):
    training = BENCHMARKS[wildcards.benchmark].training
    return [input_frames(wildcards.benchmark, t, training["rate"], describer_of(wildcards))
            for t in training["traversals"]]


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
    """The features folders of the case's traversals where the match job computes its one tile
    from features, else None."""
    if not adapter_is_tiled(adapter_spec(wildcards)):
        return None
    return case_features(wildcards)


rule fit:
    input:
        training_frames,
    output:
        directory("results/models/{benchmark}/{training}/{describer}"),
    params:
        spec=describer_of,
    threads: 2
    resources:
        mem_mb=4000,
        runtime=60,
    log:
        "logs/models/{benchmark}/{training}/{describer}.log",
    benchmark:
        "logs/benchmarks/models/{benchmark}/{training}/{describer}.tsv"
    shell:
        "{PLACEBENCH_CLI} fit {params.spec:q} {input:q} --out {output:q} > {log:q} 2>&1"


rule describe:
    input:
        unpack(describe_inputs),
    output:
        directory("results/features/{benchmark}/{traversal}/{rate}/{describer}"),
    params:
        spec=describer_of,
        sides=describe_arguments,
        model=model_argument,
    threads: 2
    resources:
        mem_mb=2000,
        runtime=30,
    log:
        "logs/features/{benchmark}/{traversal}/{rate}/{describer}.log",
    benchmark:
        "logs/benchmarks/features/{benchmark}/{traversal}/{rate}/{describer}.tsv"
    shell:
        "{PLACEBENCH_CLI} describe {params.spec:q} {input.frames:q} --out {output:q} {params.sides} {params.model}"
        " > {log:q} 2>&1"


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
        sides=case_sides,
    output:
        temp("results/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.npy"),
    params:
        spec=adapter_spec,
        width=frame_width,
    threads: 2
    resources:
        mem_mb=2000,
        runtime=30,
    log:
        "logs/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.log",
    benchmark:
        "logs/benchmarks/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.tsv"
    shell:
        "{TILES_CLI} tile {params.spec:q} {input.plan:q} --features {input.features:q} --frames {input.sides:q}"
        " --width {params.width}"
        " --row {wildcards.row} --col {wildcards.col} --out {output:q}"
        " --case {wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair} > {log:q} 2>&1"
