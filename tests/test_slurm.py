"""The workflow on a real single-node SLURM cluster, started and stopped by the tests.

The cluster comes from Debian's packages (``.ci/slurm/install.sh``); the ``slurm_cluster`` fixture
starts munged, slurmctld and slurmd with ``.ci/slurm/start.sh`` and stops every daemon it started,
by PID, with ``.ci/slurm/stop.sh``. Without root or without the binaries (a user's machine) the
tests skip with the reason; under CI (``CI=true``) a missing cluster fails the run instead.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from ci_helpers import skip_unless_ci
from tile_helpers import MINI_BENCHMARK, differing_tables, executed_outputs, make_mini_project, table_files
from workflow_helpers import run_snakemake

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
        skip_unless_ci(reason)
    state = tmp_path_factory.mktemp("slurm")
    try:
        # the watcher stops the daemons even if this session is killed before its teardown
        started = subprocess.run([str(CI_SLURM / "start.sh"), str(state)], capture_output=True, text=True,
                                 timeout=180, env={**os.environ, "PLACEBENCH_SLURM_OWNER_PID": str(os.getpid())})
        if started.returncode == 3:
            pytest.skip(f"another SLURM test cluster is running on this machine: {started.stderr.strip()}")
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


# -- the workflow under SLURM ----------------------------------------------------------------------

SUBMITTED = re.compile(r"Job (\d+) has been submitted with SLURM jobid (\d+) \(log: (\S+)\)")
#: The mini benchmark's season pair with SeqSLAM alone: each level of the workflow's graph is a round
#: of SLURM jobs and status checks, so the test runs as few as show the workflow on the cluster.
SLURM_BENCHMARK = {**MINI_BENCHMARK, "protocols": {"seasons": MINI_BENCHMARK["protocols"]["seasons"]},
                   "adapters": ["seqslam"]}
#: 30 x 30 frames in 16-frame tiles: 2 x 2 tiles.
SLURM_TILE_SIZE = 16
SLURM_LIMIT_S = 600


def test_workflow_on_slurm_gives_the_local_tables_and_really_runs_on_slurm(slurm_cluster, embedded_mini_dataset,
                                                                          tmp_path):
    local = make_mini_project(tmp_path / "local", embedded_mini_dataset, tile_size=SLURM_TILE_SIZE,
                              benchmark=SLURM_BENCHMARK)
    started = time.monotonic()
    local_run = run_snakemake(local, "--profile", str(ROOT / "profiles" / "local"), "all")
    local_s = time.monotonic() - started
    assert local_run.returncode == 0, local_run.stderr[-4000:]

    cluster = make_mini_project(tmp_path / "slurm", embedded_mini_dataset, tile_size=SLURM_TILE_SIZE,
                                benchmark=SLURM_BENCHMARK)
    started = time.monotonic()
    slurm_run = run_snakemake(
        cluster, "all", "--profile", str(ROOT / "profiles" / "slurm"),
        "--slurm-init-seconds-before-status-checks", "9",  # a job takes 6 to 7 s here; a check that finds none finished waits 10 s more
        "--set-threads", "tile=1",  # the test node has 2 CPUs: one-CPU tile jobs run two at a time
        prefix=("timeout", "-k", "10", str(SLURM_LIMIT_S)), timeout_s=SLURM_LIMIT_S,
    )
    slurm_s = time.monotonic() - started
    print(f"local run {local_s:.1f} s, SLURM run {slurm_s:.1f} s")
    assert slurm_run.returncode == 0, slurm_run.stderr[-6000:]

    assert differing_tables(local, cluster) == []
    assert {"results/tables/mini/metrics.csv", "reports/mini/leaderboard.csv"} <= {str(p) for p in table_files(cluster)}

    # SLURM really ran every job: each was submitted, scheduled on the node and completed there
    submitted = SUBMITTED.findall(slurm_run.stderr)
    steps = int(re.findall(r"(\d+) of \d+ steps \(100%\) done", slurm_run.stderr)[-1])
    assert len(submitted) == steps - 1  # every job but the target rule `all`
    log = slurm_cluster.controller_log.read_text()
    rules = []
    for _, job_id, _ in submitted:
        record = slurm_cluster.job_record(job_id)
        assert record["JobState"] == "COMPLETED", record
        assert record["NodeList"] == "localhost" and Path(record["WorkDir"]) == cluster
        assert f"_job_complete: JobId={job_id} done" in log
        rules.append(record["Comment"].split("_wildcards_")[0].removeprefix("rule_"))
    assert rules.count("tile") == 4
    assert {"tile_plan", "evaluate", "frames", "report"} <= set(rules)
    assert "adapter_mini_seasons" in rules  # one adapter rule per benchmark and protocol
    assert len(executed_outputs(local_run.stderr, "tile")) == 4  # the local run used the same tiles
