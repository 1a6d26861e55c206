"""tools/compare_outputs.py: two runs' tables and leaderboards compared byte for byte."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from workflow_helpers import REPO

SCRIPT = REPO / "tools" / "compare_outputs.py"


def project(root: Path, *, metrics: bytes, commit: str) -> Path:
    (root / "results" / "tables" / "b").mkdir(parents=True)
    (root / "results" / "tables" / "b" / "metrics.csv").write_bytes(metrics)
    (root / "site" / "b").mkdir(parents=True)
    (root / "site" / "b" / "index.html").write_text(f"<li>commit <code>{commit}</code></li>")
    (root / "site" / "index.html").write_text("<p>b</p>")
    return root


def compare(*args: Path | str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True)


def test_identical_runs_pass_and_a_changed_byte_or_a_missing_file_fails(tmp_path):
    reference = project(tmp_path / "a", metrics=b"auc\n0.5\n", commit="a" * 40)
    same = project(tmp_path / "b", metrics=b"auc\n0.5\n", commit="a" * 40)
    changed = project(tmp_path / "c", metrics=b"auc\n0.6\n", commit="a" * 40)
    done = compare(reference, same)
    assert done.returncode == 0 and "3 of 3 files byte-identical" in done.stdout
    done = compare(reference, changed)
    assert done.returncode == 1 and "differs: results/tables/b/metrics.csv" in done.stdout
    (same / "site" / "index.html").unlink()
    done = compare(reference, same)
    assert done.returncode == 1 and f"only in {reference}: site/index.html" in done.stdout


def test_pages_of_two_commits_are_told_apart_from_real_differences(tmp_path):
    reference = project(tmp_path / "a", metrics=b"x", commit="a" * 40)
    other = project(tmp_path / "b", metrics=b"x", commit="b" * 40 + "-dirty")
    (other / "site" / "index.html").write_text("<p>b and more</p>")
    done = compare(reference, other, "--benchmark", "b")
    assert done.returncode == 1
    assert done.stdout.splitlines()[0] == "differs only in the git commit: site/b/index.html"
    assert "site/index.html" not in done.stdout and "1 of 2 files byte-identical" in done.stdout
