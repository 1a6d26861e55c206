#!/usr/bin/env bash
# Install a single-node SLURM cluster's packages from Debian (slurmctld, slurmd, client, munge).
# Idempotent: does nothing when the binaries are already there. Needs root on Debian.
set -euo pipefail

needed=(munged munge slurmctld slurmd sinfo sbatch squeue scontrol)
missing=()
for binary in "${needed[@]}"; do
    command -v "$binary" >/dev/null 2>&1 || [ -x "/usr/sbin/$binary" ] || missing+=("$binary")
done
if [ "${#missing[@]}" -eq 0 ]; then
    echo "slurm: packages already installed ($(dpkg-query -W -f '${Version}' slurmctld 2>/dev/null || echo "not from Debian"))"
    exit 0
fi
if [ "$(id -u)" -ne 0 ] || [ ! -f /etc/debian_version ]; then
    echo "slurm: missing ${missing[*]}; installing them needs root on Debian, skipping" >&2
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends slurm-wlm munge
echo "slurm: installed slurm $(dpkg-query -W -f '${Version}' slurmctld) on Debian $(cat /etc/debian_version)"
