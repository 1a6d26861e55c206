# The embedded default dataset, rendered by the project from a seed.


rule embedded_dataset:
    output:
        card=f"{EMBEDDED_DIR}/dataset.json",
        files=multiext(f"{EMBEDDED_DIR}/", "summer.mp4", "winter.mp4", "dusk.mp4",
                       "summer.gps.csv", "winter.gps.csv", "dusk.gps.csv"),
    params:
        cli=PLACEBENCH,
        folder=embedded_folder,
        options=embedded_options(),
    threads: 2
    resources:
        mem_mb=2000,
        runtime=20,
    log:
        "logs/embedded_dataset.log",
    benchmark:
        "logs/benchmarks/embedded_dataset.tsv"
    shell:
        "{params.cli} embedded-dataset {params.folder:q} {params.options} --workers {threads} > {log:q} 2>&1"


# Its training traversal (another world of the generator), rendered only where a benchmark names it.
rule embedded_training:
    output:
        card=f"{EMBEDDED_DIR}/training.json",
        files=multiext(f"{EMBEDDED_DIR}/", "training.mp4", "training.gps.csv"),
    params:
        cli=PLACEBENCH,
        folder=embedded_folder,
        options=embedded_options(),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=20,
    log:
        "logs/embedded_training.log",
    benchmark:
        "logs/benchmarks/embedded_training.tsv"
    shell:
        "{params.cli} embedded-dataset {params.folder:q} {params.options} --training > {log:q} 2>&1"
