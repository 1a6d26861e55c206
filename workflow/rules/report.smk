# The comparison report of each benchmark: leaderboard, viewpoint test, figures and provenance.


rule report:
    input:
        unpack(report_inputs),
    output:
        md=f"{REPORTS}/{{benchmark}}/report.md",
        html=f"{REPORTS}/{{benchmark}}/report.html",
        tables=multiext(f"{REPORTS}/{{benchmark}}/", "leaderboard.csv", "leaderboard.parquet", "crop_shift.csv",
                        "crop_shift.parquet", "comparisons.csv"),
        figures=multiext(f"{REPORTS}/{{benchmark}}/", "crop_shift.png", "pr.png"),
        experiments=directory(f"{REPORTS}/{{benchmark}}/experiments"),
        protocols=directory(f"{REPORTS}/{{benchmark}}/protocols"),
        paper=directory(f"{REPORTS}/{{benchmark}}/paper"),
        provenance=f"{REPORTS}/{{benchmark}}/provenance.json",
    params:
        cli=PLACEBENCH,
        benchmark=benchmark_arguments,
        inputs=report_options,
        folder=report_dir,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/reports/{benchmark}.log",
    shell:
        "{params.cli} report {params.benchmark} --metrics {input.metrics:q} --curves {input.curves:q}"
        " --queries {input.queries:q} {params.inputs} --out-dir {params.folder:q} > {log:q} 2>&1"


# The route map of a benchmark that has one: its GPS logs overlaid, and each log's defects counted.


rule route_map:
    input:
        logs=report_route_logs,
    output:
        figure=f"{REPORTS}/{{benchmark}}/route_map.png",
        counts=f"{REPORTS}/{{benchmark}}/route_map.parquet",
    params:
        cli=PLACEBENCH,
        benchmark=benchmark_arguments,
        logs=route_log_options,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/reports/{benchmark}.route_map.log",
    shell:
        "{params.cli} route-map {params.benchmark} {params.logs} --out-figure {output.figure:q}"
        " --out-counts {output.counts:q} > {log:q} 2>&1"


# The distance matrices of each case of the ranked protocol, one picture per algorithm with a
# describe stage, from the features its describe jobs wrote (placebench.reporting.pairmatrix). One
# job draws a case's pictures, so each benchmark has its own rule.
for _bench in [b for b in BENCHMARKS.values() if matrix_describers(b)]:

    rule:
        name:
            f"pair_matrix_{re.sub(r'[^A-Za-z0-9]', '_', _bench.name)}"
        input:
            features=pair_matrix_features,
            sides=case_sides,
            gt="results/cases/{benchmark}/{protocol}/{pair}/gt.parquet",
        output:
            pair_matrix_outputs(_bench),
        wildcard_constraints:
            benchmark=re.escape(_bench.name),
        params:
            cli=PLACEBENCH,
            matrices=pair_matrix_options,
        threads: 1
        resources:
            mem_mb=2000,
            runtime=10,
        log:
            "logs/matrices/{benchmark}/{protocol}/{pair}.log",
        shell:
            "{params.cli} pair-matrix {input.gt:q} --frames {input.sides:q} {params.matrices} > {log:q} 2>&1"


# Example matches of the adapters the definition's examples names, on each case of the ranked
# protocol: query, matched and true frames side by side (placebench.reporting.examples).
rule example_matches:
    input:
        unpack(example_inputs),
    output:
        f"{REPORTS}/{{benchmark}}/examples/{{protocol}}/{{pair}}/{{adapter}}.png",
    params:
        cli=PLACEBENCH,
        spec=example_spec,
        queries=example_queries,
        title=example_title,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/examples/{benchmark}/{protocol}/{pair}/{adapter}.log",
    shell:
        "{params.cli} example-matches {params.spec:q} {input.gt:q} {input.matches:q} --db {input.db:q}"
        " --query {input.query:q} --frames {input.frames:q} --queries {params.queries} --title {params.title:q}"
        " --out {output:q} > {log:q} 2>&1"


# What each adapter's runs cost, from the benchmark files of its jobs (placebench.reporting.costs). Not a
# result table: times depend on the machine and its load.


rule costs:
    input:
        cost_inputs,
    output:
        "results/costs/{benchmark}.json",
    params:
        cli=PLACEBENCH,
        benchmark=benchmark_arguments,
        runs=cost_runs_json,
        views=ranked_view_count,
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/costs/{benchmark}.log",
    shell:
        "{params.cli} costs {params.benchmark} --runs {params.runs:q} --views {params.views} --out {output:q}"
        " > {log:q} 2>&1"


# The results bundle of each benchmark and the site built from all of them (docs/site.md).


rule bundle:
    input:
        unpack(bundle_inputs),
    output:
        directory("results/bundles/{benchmark}"),
    params:
        cli=PLACEBENCH,
        benchmark=benchmark_arguments,
        reports=REPORTS,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/bundles/{benchmark}.log",
    shell:
        "{params.cli} export {params.benchmark} --reports {params.reports:q} --output {output:q} > {log:q} 2>&1"


rule site:
    input:
        bundles=expand("results/bundles/{benchmark}", benchmark=sorted(BENCHMARKS)),
    output:
        directory("site"),
    params:
        cli=PLACEBENCH,
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    log:
        "logs/site.log",
    shell:
        "{params.cli} publish {input.bundles:q} --output {output:q} > {log:q} 2>&1"
