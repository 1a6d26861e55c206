# Real-data configuration: the embedded benchmark plus the Nordland 64x32 thumbnails beside the
# project. Run with `snakemake -j2 all --configfile config/nordland.yaml`.
benchmarks:
  - benchmarks/embedded.yaml
  - benchmarks/nordland-64x32.yaml
data:
  embedded: resources/embedded
  nordland-64x32: ../shared/data/nordland-64x32
  nordland-gps: ../shared/data/nordland-gps
embedded:
  seed: 2013
reports: reports
