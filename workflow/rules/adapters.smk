# Adapter runs: every adapter on every case, on the full images and on every crop of the
# viewpoint test (one job writes all views).


rule adapter:
    input:
        db="results/cases/{benchmark}/{protocol}/{pair}/db.parquet",
        query="results/cases/{benchmark}/{protocol}/{pair}/query.parquet",
    output:
        expand("results/matches/{{benchmark}}/{{protocol}}/{{pair}}/{{adapter}}/{view}.parquet", view=VIEWS),
    params:
        spec=adapter_spec,
    threads: 2
    resources:
        mem_mb=4000,
        runtime=60,
    log:
        "logs/matches/{benchmark}/{protocol}/{pair}/{adapter}.log",
    benchmark:
        "logs/benchmarks/matches/{benchmark}/{protocol}/{pair}/{adapter}.tsv"
    run:
        run_adapter(params.spec, db=input.db, query=input.query, views=dict(zip(VIEWS, output)))
