# Evaluation cases: what each protocol builds (placebench.protocols), each with its ground truth.


rule case:
    input:
        unpack(case_inputs),
    output:
        db="results/cases/{benchmark}/{protocol}/{pair}/db.parquet",
        query="results/cases/{benchmark}/{protocol}/{pair}/query.parquet",
        gt="results/cases/{benchmark}/{protocol}/{pair}/gt.parquet",
        soft="results/cases/{benchmark}/{protocol}/{pair}/soft.parquet",
    params:
        cli=PLACEBENCH,
        benchmark=benchmark_arguments,
        inputs=input_options,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/cases/{benchmark}/{protocol}/{pair}.log",
    shell:
        "{params.cli} case {params.benchmark} --protocol {wildcards.protocol:q} --pair {wildcards.pair:q}"
        " {params.inputs} --out-db {output.db:q} --out-query {output.query:q} --out-gt {output.gt:q}"
        " --out-soft {output.soft:q} > {log:q} 2>&1"
