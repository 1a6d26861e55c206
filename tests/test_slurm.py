"""The workflow on a real single-node SLURM cluster, started and stopped by the tests.

The cluster comes from Debian's packages (``.ci/slurm/install.sh``); the ``slurm_cluster`` fixture
starts munged, slurmctld and slurmd with ``.ci/slurm/start.sh`` and stops every daemon it started,
by PID, with ``.ci/slurm/stop.sh``. Without root or without the binaries (a user's machine) the
tests skip with the reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

pytestmark = pytest.mark.slurm

ROOT = Path(__file__).resolve().parents[1]
CI_SLURM = ROOT / ".ci" / "slurm"
DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("munge", "unmunge", "sbatch", "squeue", "scontrol", "sinfo")
MARKER = "# written by placebench .ci/slurm/start.sh"


@dataclass(frozen=True)
class SlurmCluster:
    """A running test cluster; ``state`` holds its configuration, logs and recorded PIDs."""

    state: Path

    @property
    def controller_log(self) -> Path:
        return self.state / "slurmctld.log"

    def job_record(self, job_id: str) -> dict[str, str]:
        """``scontrol show job`` of one job as a dict (finished jobs stay listed for MinJobAge)."""
        shown = subprocess.run(["scontrol", "-o", "show", "job", job_id], capture_output=True, text=True,
                               timeout=30, check=True)
        return dict(field.split("=", 1) for field in shown.stdout.split() if "=" in field)


def _why_no_cluster() -> str | None:
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return "starting a SLURM test cluster needs root (the CI machine); not root here"
    missing = [name for name in DAEMONS + CLIENTS if not (shutil.which(name) or Path("/usr/sbin", name).exists())]
    if missing:
        return f"SLURM/munge binaries missing ({', '.join(missing)}); install them with .ci/slurm/install.sh"
    conf = Path("/etc/slurm/slurm.conf")
    if conf.exists() and MARKER not in conf.read_text(errors="replace"):
        return f"{conf} belongs to a real SLURM site; not starting a test cluster here"
    return None


@pytest.fixture(scope="session")
def slurm_cluster(tmp_path_factory) -> SlurmCluster:
    reason = _why_no_cluster()
    if reason:
        pytest.skip(reason)
    state = tmp_path_factory.mktemp("slurm")
    try:
        started = subprocess.run([str(CI_SLURM / "start.sh"), str(state)], capture_output=True, text=True,
                                 timeout=180)
        if started.returncode != 0:
            pytest.fail(f"SLURM test cluster did not start:\n{started.stdout}\n{started.stderr}")
        yield SlurmCluster(state)
    finally:
        subprocess.run([str(CI_SLURM / "stop.sh"), str(state)], capture_output=True, text=True, timeout=120)


def wait_for_job(cluster: SlurmCluster, job_id: str, *, timeout_s: float = 60) -> dict[str, str]:
    """The job's record once it has left the queue (any final state)."""
    deadline = time.monotonic() + timeout_s
    while True:
        record = cluster.job_record(job_id)
        if record["JobState"] not in ("PENDING", "CONFIGURING", "RUNNING", "COMPLETING"):
            return record
        if time.monotonic() > deadline:
            raise TimeoutError(f"SLURM job {job_id} still {record['JobState']} after {timeout_s} s")
        time.sleep(0.5)


def test_cluster_runs_a_batch_job_on_its_node_with_the_requested_memory(slurm_cluster, tmp_path):
    out = tmp_path / "job.txt"
    script = f'echo "$SLURM_JOB_ID $SLURMD_NODENAME $SLURM_MEM_PER_NODE $SLURM_CPUS_PER_TASK" > {out}'
    submitted = subprocess.run(
        ["sbatch", "--parsable", "--mem", "300", "--cpus-per-task", "2", "-t", "2", "-D", str(tmp_path),
         "--wrap", script],
        capture_output=True, text=True, timeout=30, check=True,
    )
    job_id = submitted.stdout.strip().split(";")[0]

    record = wait_for_job(slurm_cluster, job_id)

    assert record["JobState"] == "COMPLETED", record
    assert out.read_text().split() == [job_id, "localhost", "300", "2"]
    log = slurm_cluster.controller_log.read_text()
    assert f"sched: Allocate JobId={job_id} NodeList=localhost" in log
    assert f"_job_complete: JobId={job_id} done" in log
