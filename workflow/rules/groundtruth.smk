# Positions of every frame, interpolated from the traversal's GPS log (ground truth by position).


rule positions:
    input:
        frames="results/frames/{benchmark}/{traversal}/{rate}.parquet",
        gps=traversal_gps,
    output:
        "results/positions/{benchmark}/{traversal}/{rate}.parquet",
    params:
        clock=gps_clock,
        max_gap_s=gps_max_gap,
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    log:
        "logs/positions/{benchmark}/{traversal}/{rate}.log",
    run:
        frame_positions(input.frames, input.gps, clock_at_video_start_s=params.clock,
                        max_gap_s=params.max_gap_s, out=output[0])
