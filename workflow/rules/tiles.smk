# Tiles: the quadratic work of an adapter on a case, a block of database frames against a block
# of query frames per job (placebench.tiles). The tile plan of a case is a checkpoint: how many
# tiles there are is known only once the case's frame tables exist.
import shlex
import sys
from functools import cache

from placebench.registry import make_adapter
from placebench.tiles import is_tiled, read_tile_plan, tile_files

# Tile jobs are shell commands of this Python: they start faster than run: jobs.
TILES_CLI = f"{shlex.quote(sys.executable)} -m placebench.tiles"

TILE_SIZE = config.get("tiles", {}).get("size", 4096)


wildcard_constraints:
    row=r"\d+",
    col=r"\d+",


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


def adapter_inputs(wildcards):
    """The case; for a tiled adapter also its tile plan and, when the case has more than one tile,
    every tile (a case of one tile is computed by the match job itself)."""
    inputs = {"db": f"{case_dir(wildcards)}/db.parquet", "query": f"{case_dir(wildcards)}/query.parquet"}
    if not adapter_is_tiled(adapter_spec(wildcards)):
        return inputs
    inputs["plan"] = tile_plan_of(wildcards)
    plan = read_tile_plan(inputs["plan"])
    if len(plan.tiles) > 1:
        tiles_dir = f"results/tiles/{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}/{wildcards.adapter}"
        inputs["tiles"] = list(tile_files(tiles_dir, plan).values())
    return inputs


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
        db="results/cases/{benchmark}/{protocol}/{pair}/db.parquet",
        query="results/cases/{benchmark}/{protocol}/{pair}/query.parquet",
        plan="results/tiles/{benchmark}/{protocol}/{pair}/plan.json",
    output:
        temp("results/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.npy"),
    params:
        spec=adapter_spec,
    threads: 2
    resources:
        mem_mb=2000,
        runtime=30,
    log:
        "logs/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.log",
    benchmark:
        "logs/benchmarks/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.tsv"
    shell:
        "{TILES_CLI} tile {params.spec:q} {input.db:q} {input.query:q} {input.plan:q} --row {wildcards.row}"
        " --col {wildcards.col} --out {output:q} --case {wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}"
        " > {log:q} 2>&1"
