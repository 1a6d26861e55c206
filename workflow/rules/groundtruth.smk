# Positions of every frame, interpolated from the traversal's GPS log (ground truth by position).


rule positions:
    input:
        unpack(positions_inputs),
    output:
        "results/positions/{benchmark}/{traversal}/{rate}.parquet",
    params:
        cli=PLACEBENCH,
        benchmark=benchmark_arguments,
        inputs=input_options,
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/positions/{benchmark}/{traversal}/{rate}.log",
    shell:
        "{params.cli} positions {params.benchmark} --traversal {wildcards.traversal:q} {params.inputs}"
        " --out {output:q} > {log:q} 2>&1"
