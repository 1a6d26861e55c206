# The workflow's own defaults, used by every run (Snakemake reads profiles/default/ by itself).
# One failing job (a broken adapter, say) does not stop the others: the run goes on and then
# exits non-zero, naming every job that failed.
keep-going: true
# After an interrupted run, jobs whose outputs were being written run again.
rerun-incomplete: true
show-failed-logs: true
