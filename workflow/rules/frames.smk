# Frames: each traversal once, as a frame table (FFmpeg for videos; image folders read as they are).


rule frames:
    input:
        traversal_source,
    output:
        "results/frames/{benchmark}/{traversal}/{rate}.parquet",
    params:
        cli=PLACEBENCH,
        benchmark=traversal_arguments,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    log:
        "logs/frames/{benchmark}/{traversal}/{rate}.log",
    benchmark:
        "logs/benchmarks/frames/{benchmark}/{traversal}/{rate}.tsv"
    shell:
        "{params.cli} frames {params.benchmark} --traversal {wildcards.traversal:q} --rate {wildcards.rate:q}"
        " --out {output:q} > {log:q} 2>&1"


# The frames of an input an adapter declares (its size, colour: placebench.adapters.Input), once
# per traversal and rate where an adapter of the benchmark describes them.
rule frames_input:
    input:
        traversal_source,
    output:
        "results/frames/{benchmark}/{traversal}/{rate}-{input}.parquet",
    wildcard_constraints:
        input=r"(\d+x\d+|src\d+-\d+)-(rgb|grey)",
    params:
        cli=PLACEBENCH,
        benchmark=traversal_arguments,
        select=input_selection_option,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    log:
        "logs/frames/{benchmark}/{traversal}/{rate}-{input}.log",
    benchmark:
        "logs/benchmarks/frames/{benchmark}/{traversal}/{rate}-{input}.tsv"
    shell:
        "{params.cli} frames {params.benchmark} --traversal {wildcards.traversal:q} --rate {wildcards.rate:q}"
        " --input {wildcards.input:q} {params.select} --out {output:q} > {log:q} 2>&1"
