# Metrics per (case, adapter, view), then one table per benchmark.


rule evaluate:
    input:
        gt="results/cases/{benchmark}/{protocol}/{pair}/gt.parquet",
        matches=expand("results/matches/{{benchmark}}/{{protocol}}/{{pair}}/{{adapter}}/{view}.parquet", view=VIEWS),
    output:
        metrics="results/metrics/{benchmark}/{protocol}/{pair}/{adapter}.metrics.parquet",
        curves="results/metrics/{benchmark}/{protocol}/{pair}/{adapter}.curves.parquet",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/metrics/{benchmark}/{protocol}/{pair}/{adapter}.log",
    run:
        evaluate(
            input.gt, matches=dict(zip(VIEWS, input.matches)),
            out_metrics=output.metrics, out_curves=output.curves,
            labels=evaluation_labels(wildcards),
        )


rule collect_metrics:
    input:
        metrics=metric_parts,
        curves=curve_parts,
    output:
        metrics="results/tables/{benchmark}/metrics.parquet",
        metrics_csv="results/tables/{benchmark}/metrics.csv",
        curves="results/tables/{benchmark}/curves.parquet",
        curves_csv="results/tables/{benchmark}/curves.csv",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/tables/{benchmark}.log",
    run:
        collect_tables(input.metrics, input.curves, out=output)
