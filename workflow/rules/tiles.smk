# Tiles: the quadratic work of an adapter on a case, a block of database frames against a block
# of query frames per job (placebench.adapters.tiles), compared from the features the describe jobs wrote
# once per traversal, frame rate, column window and describer (placebench.adapters.features; seq(hog)
# reads hog's; each case side takes its frames' rows). An adapter that declares a fit stage is
# fitted once per benchmark on its training data (placebench.adapters.fit) before it describes.
# The tile plan of a case is a checkpoint: how many tiles there are is known only once the
# case's frame tables exist. A describer whose fit learns which training frames show the same
# place (fit_needs_places) is also given them: the training traversals' positions (ground truth by
# position) or the frame tables' source frame numbers (frame-synchronised).
# The functions these rules use are in common.smk.

TILE_SIZE = config.get("tiles", {}).get("size", 4096)


wildcard_constraints:
    row=r"\d+",
    col=r"\d+",
    side="db|query",
    describer=_alternatives(d for b in BENCHMARKS.values() for d in describers(b)),
    training=_alternatives(b.training["name"] for b in BENCHMARKS.values() if b.training),


rule fit:
    input:
        unpack(fit_inputs),
    output:
        directory("results/models/{benchmark}/{training}/{describer}"),
    params:
        cli=PLACEBENCH,
        spec=describer_of,
        places=fit_places_options,
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    log:
        "logs/models/{benchmark}/{training}/{describer}.log",
    benchmark:
        "logs/benchmarks/models/{benchmark}/{training}/{describer}.tsv"
    shell:
        "{params.cli} fit {params.spec:q} {input.frames:q} --out {output:q} {params.places} --threads {threads}"
        " > {log:q} 2>&1"


# Fit and describe jobs take one CPU each: a run has many of them (traversals x describers) and
# runs them side by side, which keeps the CPUs busier than one job's threads do.
rule describe:
    input:
        unpack(describe_inputs),
    output:
        directory("results/features/{benchmark}/{traversal}/{rate}/{describer}"),
    params:
        cli=PLACEBENCH,
        spec=describer_of,
        windows=describe_arguments,
        model=model_argument,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    log:
        "logs/features/{benchmark}/{traversal}/{rate}/{describer}.log",
    benchmark:
        "logs/benchmarks/features/{benchmark}/{traversal}/{rate}/{describer}.tsv"
    shell:
        "{params.cli} describe {params.spec:q} {input.frames:q} --out {output:q} {params.windows} {params.model}"
        " --threads {threads} > {log:q} 2>&1"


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
        sides=case_sides,
    output:
        temp("results/tiles/{benchmark}/{protocol}/{pair}/{adapter}/r{row}-c{col}.npy"),
    params:
        cli=PLACEBENCH,
        spec=adapter_spec,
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
        "{params.cli} tile {params.spec:q} {input.plan:q} --features {input.features:q} --frames {input.sides:q}"
        " --width {params.width}"
        " --row {wildcards.row} --col {wildcards.col} {params.views} --out {output:q}"
        " --case {wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair} > {log:q} 2>&1"
