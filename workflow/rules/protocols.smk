# Evaluation cases: what each protocol builds (placebench.protocols), each with its ground truth.


rule case:
    input:
        unpack(case_inputs),
    output:
        db="results/cases/{benchmark}/{protocol}/{pair}/db.parquet",
        query="results/cases/{benchmark}/{protocol}/{pair}/query.parquet",
        gt="results/cases/{benchmark}/{protocol}/{pair}/gt.parquet",
        soft="results/cases/{benchmark}/{protocol}/{pair}/soft.parquet",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/cases/{benchmark}/{protocol}/{pair}.log",
    run:
        build_case(
            BENCHMARKS[wildcards.benchmark],
            BENCHMARKS[wildcards.benchmark].case(wildcards.protocol, wildcards.pair),
            **{name: input[name] for name in input.keys()},
            out_db=output.db, out_query=output.query, out_gt=output.gt, out_soft=output.soft,
        )
