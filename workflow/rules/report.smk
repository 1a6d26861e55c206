# The comparison report of each benchmark: leaderboard, viewpoint test, figures and provenance.


rule report:
    input:
        unpack(report_inputs),
    output:
        md=f"{REPORTS}/{{benchmark}}/report.md",
        html=f"{REPORTS}/{{benchmark}}/report.html",
        leaderboard=f"{REPORTS}/{{benchmark}}/leaderboard.csv",
        crop_shift=f"{REPORTS}/{{benchmark}}/crop_shift.csv",
        provenance=f"{REPORTS}/{{benchmark}}/provenance.json",
    params:
        route_logs=report_route_logs,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/reports/{benchmark}.log",
    run:
        make_report(BENCHMARKS[wildcards.benchmark], metrics=input.metrics, curves=input.curves, queries=input.queries,
                    frames=input.frames, loops=input.loops, route_logs=params.route_logs,
                    route_counts=next((f for f in input.route_map if f.endswith(".parquet")), None),
                    out_dir=Path(output.md).parent)


# The route map of a benchmark that has one: its GPS logs overlaid, and each log's defects counted.


rule route_map:
    input:
        logs=lambda wildcards: list(report_route_logs(wildcards).values()),
    output:
        figure=f"{REPORTS}/{{benchmark}}/route_map.png",
        counts=f"{REPORTS}/{{benchmark}}/route_map.parquet",
    params:
        logs=report_route_logs,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/reports/{benchmark}.route_map.log",
    run:
        draw_route_map(BENCHMARKS[wildcards.benchmark], params.logs, out_figure=output.figure, out_counts=output.counts)


# The distance matrix of each case of the ranked protocol, per algorithm with a describe stage,
# from the features its describe jobs wrote (placebench.pairmatrix).
rule pair_matrix:
    input:
        db="results/features/{benchmark}/{protocol}/{pair}/db/{describer}",
        query="results/features/{benchmark}/{protocol}/{pair}/query/{describer}",
        gt="results/cases/{benchmark}/{protocol}/{pair}/gt.parquet",
    output:
        f"{REPORTS}/{{benchmark}}/matrices/{{protocol}}/{{pair}}/{{describer}}.png",
    params:
        cli=PLACEBENCH_CLI,
        spec=describer_of,
        title=pair_matrix_title,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/matrices/{benchmark}/{protocol}/{pair}/{describer}.log",
    shell:
        "{params.cli} pair-matrix {params.spec:q} {input.db:q} {input.query:q} {input.gt:q} --out {output:q}"
        " --title {params.title:q} > {log:q} 2>&1"


# What each adapter's runs cost, from the benchmark files of its jobs (placebench.costs). Not a
# result table: times depend on the machine and its load.


rule costs:
    input:
        cost_inputs,
    output:
        "results/costs/{benchmark}.json",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/costs/{benchmark}.log",
    run:
        measure_costs(BENCHMARKS[wildcards.benchmark], runs=cost_runs(wildcards), views=ranked_view_count(wildcards),
                      out=output[0])


# The results bundle of each benchmark and the site built from all of them (docs/site.md).


rule bundle:
    input:
        unpack(bundle_inputs),
    output:
        directory("results/bundles/{benchmark}"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/bundles/{benchmark}.log",
    run:
        export_run(BENCHMARKS[wildcards.benchmark], reports=REPORTS, out=output[0])


rule site:
    input:
        bundles=expand("results/bundles/{benchmark}", benchmark=sorted(BENCHMARKS)),
    output:
        "site/index.html",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/site.log",
    run:
        build_site(input.bundles, Path(output[0]).parent)
