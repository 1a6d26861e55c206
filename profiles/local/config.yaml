# Site policy for one machine: `snakemake --profile profiles/local all`.
# Rules declare what each job needs (threads, mem_mb, runtime); this file says what the machine has.
cores: 2
# Memory Snakemake may hand out to concurrent jobs (MB); jobs wait rather than exceed it.
resources:
  mem_mb: 8000
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
latency-wait: 5
