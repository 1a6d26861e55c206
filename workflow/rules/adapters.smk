# Adapter runs: every adapter on every case, on the full images and on every crop of the
# viewpoint test (one job writes all views). An adapter that declares its stages (describe,
# compare, search) is computed by tiles (tiles.smk) that this job reads and searches; a matcher
# that only implements match() runs here on the whole case.


include: "tiles.smk"


# The outputs are one file per view of the protocol, so each benchmark's protocol has its own rule.
for _bench, _protocol in [(b, p) for b in BENCHMARKS.values() for p in b.protocols]:

    rule:
        name:
            f"adapter_{re.sub(r'[^A-Za-z0-9]', '_', _bench.name)}_{re.sub(r'[^A-Za-z0-9]', '_', _protocol)}"
        input:
            unpack(adapter_inputs),
        output:
            expand("results/matches/{{benchmark}}/{{protocol}}/{{pair}}/{{adapter}}/{view}.parquet",
                   view=_bench.view_names(_protocol)),
        wildcard_constraints:
            benchmark=re.escape(_bench.name),
            protocol=re.escape(_protocol),
        params:
            cli=PLACEBENCH,
            spec=adapter_spec,
            case=case_name,
            views=adapter_view_options,
            inputs=adapter_input_options,
        threads: match_threads
        resources:
            mem_mb=4000,
            runtime=60,
        log:
            "logs/matches/{benchmark}/{protocol}/{pair}/{adapter}.log",
        benchmark:
            "logs/benchmarks/matches/{benchmark}/{protocol}/{pair}/{adapter}.tsv"
        shell:
            "{params.cli} adapter {params.spec:q} {params.inputs} {params.views} --case {params.case:q}"
            " --threads {threads} > {log:q} 2>&1"
