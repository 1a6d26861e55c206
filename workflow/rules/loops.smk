# Loop closure: the self-similarity matrix of a traversal and loop-closure proposals.


rule loop_closure:
    input:
        unpack(loop_inputs),
    output:
        metrics="results/loops/{benchmark}/{sequence}/{adapter}.parquet",
        figure=f"{REPORTS}/{{benchmark}}/loops/{{sequence}}-{{adapter}}.png",
    params:
        spec=loop_adapter_spec,
    threads: 2
    resources:
        mem_mb=4000,
        runtime=30,
    log:
        "logs/loops/{benchmark}/{sequence}/{adapter}.log",
    run:
        loop_closure(
            BENCHMARKS[wildcards.benchmark], wildcards.sequence, params.spec,
            frames=input.frames, positions=input.get("positions", []),
            out_metrics=output.metrics, out_figure=output.figure,
        )
