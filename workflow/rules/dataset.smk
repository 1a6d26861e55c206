# The embedded default dataset, rendered by the project from a seed.


rule embedded_dataset:
    output:
        card=f"{EMBEDDED_DIR}/dataset.json",
        files=multiext(f"{EMBEDDED_DIR}/", "summer.mp4", "winter.mp4", "dusk.mp4",
                       "summer.gps.csv", "winter.gps.csv", "dusk.gps.csv"),
    params:
        seed=config.get("embedded", {}).get("seed", 2013),
        duration_s=config.get("embedded", {}).get("duration_s"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=20,
    log:
        "logs/embedded_dataset.log",
    benchmark:
        "logs/benchmarks/embedded_dataset.tsv"
    run:
        generate_embedded(EMBEDDED_DIR, seed=params.seed, duration_s=params.duration_s)
