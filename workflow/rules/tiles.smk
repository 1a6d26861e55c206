# Tiles: the quadratic work of an adapter on a case, a block of database frames against a block
# of query frames per job (placebench.tiles), compared from the features the describe jobs wrote
# once per case side, column window and describer (placebench.features; seq(hog) reads hog's).
# The tile plan of a case is a checkpoint: how many tiles there are is known only once the
# case's frame tables exist.
# The functions these rules use are in common.smk.

TILE_SIZE = config.get("tiles", {}).get("size", 4096)


wildcard_constraints:
    row=r"\d+",
    col=r"\d+",
    side="db|query",
    describer=_alternatives(describer_name(a) for b in BENCHMARKS.values() for a in b.adapters),


rule describe:
    input:
        frames="results/cases/{benchmark}/{protocol}/{pair}/{side}.parquet",
    output:
        directory("results/features/{benchmark}/{protocol}/{pair}/{side}/{describer}"),
    params:
        cli=PLACEBENCH,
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
        "{params.cli} describe {params.spec:q} {input.frames:q} {params.windows} > {log:q} 2>&1"


checkpoint tile_plan:
    input:
        db="results/cases/{benchmark}/{protocol}/{pair}/db.parquet",
        query="results/cases/{benchmark}/{protocol}/{pair}/query.parquet",
    output:
        "results/tiles/{benchmark}/{protocol}/{pair}/plan.json",
    params:
        cli=PLACEBENCH,
        size=TILE_SIZE,
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    log:
        "logs/tiles/{benchmark}/{protocol}/{pair}/plan.log",
    shell:
        "{params.cli} tile-plan {input.db:q} {input.query:q} --size {params.size} --out {output:q} > {log:q} 2>&1"


rule tile:
    input:
        plan="results/tiles/{benchmark}/{protocol}/{pair}/plan.json",
        features=case_features,
    output:
        temp("results/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.npy"),
    params:
        cli=PLACEBENCH,
        spec=adapter_spec,
        features=features_dir,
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
        "{params.cli} tile {params.spec:q} {input.plan:q} --features {params.features:q} --width {params.width}"
        " --row {wildcards.row} --col {wildcards.col} --out {output:q}"
        " --case {wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair} > {log:q} 2>&1"
