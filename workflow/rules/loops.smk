# Loop closure: the self-similarity matrix of a traversal and loop-closure proposals.


rule loop_closure:
    input:
        unpack(loop_inputs),
    output:
        metrics="results/loops/{benchmark}/{sequence}/{adapter}.parquet",
        figure=f"{REPORTS}/{{benchmark}}/loops/{{sequence}}-{{adapter}}.png",
    params:
        cli=PLACEBENCH,
        benchmark=benchmark_arguments,
        spec=loop_adapter_spec,
        inputs=input_options,
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    log:
        "logs/loops/{benchmark}/{sequence}/{adapter}.log",
    shell:
        "{params.cli} loop-closure {params.benchmark} --sequence {wildcards.sequence:q} --adapter {params.spec:q}"
        " {params.inputs} --out-metrics {output.metrics:q} --out-figure {output.figure:q} > {log:q} 2>&1"
