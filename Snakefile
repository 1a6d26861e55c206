# placebench: `snakemake -j2 all` regenerates every table, figure and report.
from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/dataset.smk"
include: "workflow/rules/frames.smk"
include: "workflow/rules/groundtruth.smk"
include: "workflow/rules/protocols.smk"
include: "workflow/rules/adapters.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/loops.smk"
include: "workflow/rules/report.smk"


rule all:
    input:
        all_reports(),
        "site",
