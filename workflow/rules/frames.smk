# Frames: each traversal once, as a frame table (FFmpeg for videos; image folders read as they are).


rule frames:
    input:
        traversal_source,
    output:
        "results/frames/{benchmark}/{traversal}/{rate}.parquet",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    log:
        "logs/frames/{benchmark}/{traversal}/{rate}.log",
    benchmark:
        "logs/benchmarks/frames/{benchmark}/{traversal}/{rate}.tsv"
    run:
        extract_traversal(
            BENCHMARKS[wildcards.benchmark], wildcards.traversal, wildcards.rate,
            data_dir=data_dir(BENCHMARKS[wildcards.benchmark]), out=output[0],
        )


# The frames of an input an adapter declares (its size, colour: placebench.adapters.Input), once
# per traversal and rate where an adapter of the benchmark describes them.
rule frames_input:
    input:
        traversal_source,
    output:
        "results/frames/{benchmark}/{traversal}/{rate}-{input}.parquet",
    wildcard_constraints:
        input=r"\d+x\d+-(rgb|grey)",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    log:
        "logs/frames/{benchmark}/{traversal}/{rate}-{input}.log",
    benchmark:
        "logs/benchmarks/frames/{benchmark}/{traversal}/{rate}-{input}.tsv"
    run:
        extract_traversal(
            BENCHMARKS[wildcards.benchmark], wildcards.traversal, wildcards.rate,
            data_dir=data_dir(BENCHMARKS[wildcards.benchmark]), out=output[0], input=wildcards.input,
        )
