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
                    out_dir=Path(output.md).parent)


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
