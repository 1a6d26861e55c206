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
