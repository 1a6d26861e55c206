# Metrics per case (every adapter and view of it), then one table per benchmark.


rule evaluate:
    input:
        unpack(evaluate_inputs),
    output:
        metrics="results/metrics/{benchmark}/{protocol}/{pair}.metrics.parquet",
        curves="results/metrics/{benchmark}/{protocol}/{pair}.curves.parquet",
        queries="results/metrics/{benchmark}/{protocol}/{pair}.queries.parquet",
    params:
        runs=case_runs,
        labels=case_labels,
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/metrics/{benchmark}/{protocol}/{pair}.log",
    run:
        evaluate(input.gt, runs=params.runs, labels=params.labels, out_metrics=output.metrics,
                 out_curves=output.curves, out_queries=output.queries, query=input.query, soft=input.get("soft"))


rule collect_metrics:
    input:
        metrics=metric_parts,
        curves=curve_parts,
        queries=query_parts,
    output:
        metrics="results/tables/{benchmark}/metrics.parquet",
        metrics_csv="results/tables/{benchmark}/metrics.csv",
        curves="results/tables/{benchmark}/curves.parquet",
        curves_csv="results/tables/{benchmark}/curves.csv",
        queries="results/tables/{benchmark}/queries.parquet",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/tables/{benchmark}.log",
    run:
        collect_tables(input.metrics, input.curves, input.queries, out=output)
