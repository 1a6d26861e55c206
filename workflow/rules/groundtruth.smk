# Positions of every frame, interpolated from the traversal's GPS log (ground truth by position).


rule positions:
    input:
        unpack(positions_inputs),
    output:
        "results/positions/{benchmark}/{traversal}/{rate}.parquet",
    params:
        spec=traversal_spec,
        max_gap_s=gps_max_gap,
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/positions/{benchmark}/{traversal}/{rate}.log",
    run:
        traversal_positions(
            wildcards.traversal, params.spec, frames=input.frames, gps=input.gps, card=input.get("card"),
            max_gap_s=params.max_gap_s, out=output[0],
        )
