# Evaluation cases: season pairs and alternate-frame splits, each with its ground truth.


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
            db_frames=input.db_frames, query_frames=input.query_frames,
            db_positions=input.get("db_positions"), query_positions=input.get("query_positions"),
            gt_file=input.get("gt_file"), db_images=input.get("db_images"), query_images=input.get("query_images"),
            out_db=output.db, out_query=output.query, out_gt=output.gt, out_soft=output.soft,
        )
