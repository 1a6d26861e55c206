# Site policy for a SLURM cluster: `snakemake --profile profiles/slurm all`, run on a login node.
# Every rule declares its threads, mem_mb and runtime (minutes); the executor turns them into
# sbatch --cpus-per-task, --mem and -t. This file says where and how jobs are submitted.
executor: slurm
# Jobs queued or running at once.
jobs: 100
# Seconds to wait for a finished job's files to show up on the shared file system.
latency-wait: 60
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
# Job status from squeue. Sites with SLURM accounting (where `sacct` works) may use sacct instead;
# squeue needs the site's MinJobAge to be longer than the time between status checks.
slurm-status-command: squeue
# Seconds before the first status check.
slurm-init-seconds-before-status-checks: 20
# Where the jobs go. Set both for a real site; empty means the cluster's default partition and
# no account (or the one sacct reports for your recent jobs).
default-resources:
  slurm_partition: ""
  slurm_account: ""
