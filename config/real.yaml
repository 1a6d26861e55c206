# Every benchmark, with the real data beside the project (../shared/data). Run with
#   .venv/bin/snakemake -j2 all --configfile config/real.yaml
benchmarks:
  - benchmarks/embedded.yaml
  - benchmarks/nordland-64x32.yaml
  - benchmarks/corridor.yaml
  - benchmarks/gopro-clip.yaml
  - benchmarks/gardens-point.yaml
data:
  embedded: resources/embedded
  nordland-64x32: ../shared/data/nordland-64x32
  nordland-gps: ../shared/data/nordland-gps
  corridor: ../shared/data/corridor
  gopro-clip: ../shared/data/video
  gardens-point: ../shared/data/gardens-point-walking
embedded:
  seed: 2013
reports: reports
