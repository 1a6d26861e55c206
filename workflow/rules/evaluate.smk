# Metrics per case (every adapter and view of it), then one table per benchmark.


rule evaluate:
    input:
        unpack(evaluate_inputs),
    output:
        metrics="results/metrics/{benchmark}/{protocol}/{pair}.metrics.parquet",
        curves="results/metrics/{benchmark}/{protocol}/{pair}.curves.parquet",
        queries="results/metrics/{benchmark}/{protocol}/{pair}.queries.parquet",
    params:
        cli=PLACEBENCH,
        case=case_name,
        runs=evaluate_options,
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/metrics/{benchmark}/{protocol}/{pair}.log",
    shell:
        "{params.cli} evaluate-case {input.gt:q} --query {input.query:q} {params.runs} --case {params.case:q}"
        " --out-metrics {output.metrics:q} --out-curves {output.curves:q} --out-queries {output.queries:q}"
        " > {log:q} 2>&1"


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
    params:
        cli=PLACEBENCH,
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/tables/{benchmark}.log",
    shell:
        "{params.cli} collect-metrics --metrics {input.metrics:q} --curves {input.curves:q}"
        " --queries {input.queries:q} --out-metrics {output.metrics:q} --out-metrics-csv {output.metrics_csv:q}"
        " --out-curves {output.curves:q} --out-curves-csv {output.curves_csv:q} --out-queries {output.queries:q}"
        " > {log:q} 2>&1"
