"""Running the workflow from tests: a throw-away project folder and the snakemake command."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"

TINY_BENCHMARK = {
    "name": "tiny",
    "title": "Tiny embedded route",
    "description": "The embedded dataset, 45 s per traversal.",
    "dataset": "embedded",
    "traversals": {
        name: {"video": f"{name}.mp4", "gps": f"{name}.gps.csv", "gps_clock_card": "dataset.json"}
        for name in ("summer", "winter", "dusk")
    },
    "frames": {"fps": 1, "width": 64, "height": 32},
    "ground_truth": {"kind": "position", "radius_m": 15, "max_gap_s": 3},
    "protocols": {
        "seasons": {"kind": "season_pairs", "ranked": True, "pairs": [["summer", "winter"], ["summer", "dusk"]]},
        "alternate": {"kind": "alternate_split", "traversal": "summer", "fps": "native", "step_s": 3,
                      "offsets": ["1/3", "2/3"]},
    },
    "adapters": ["seqslam", "sad"],
    "loop_closure": {"sequences": [["summer", "winter"]], "adapters": ["sad"], "exclusion_frames": 10},
}


def make_project(root: Path, *, benchmark: dict = TINY_BENCHMARK, duration_s: float = 45) -> Path:
    (root / "config").mkdir(parents=True)
    (root / "benchmarks").mkdir()
    (root / "benchmarks" / "tiny.yaml").write_text(yaml.safe_dump(benchmark, sort_keys=False))
    config = {
        "benchmarks": ["benchmarks/tiny.yaml"],
        "data": {"embedded": "resources/embedded"},
        "embedded": {"seed": 7, "duration_s": duration_s},
        "reports": "reports",
    }
    (root / "config" / "config.yaml").write_text(yaml.safe_dump(config))
    return root


def snakemake_command(root: Path, *args: str) -> list[str]:
    """``snakemake -s <repo>/Snakefile --directory root args...``"""
    return [str(SNAKEMAKE), "-s", str(REPO / "Snakefile"), "--directory", str(root), *args]


def run_snakemake(root: Path, *args: str, env: dict[str, str] | None = None, timeout_s: int = 900,
                  prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """Run :func:`snakemake_command` (``prefix`` goes before it, e.g. timeout) and wait for it."""
    environment = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    command = [*prefix, *snakemake_command(root, *args)]
    return subprocess.run(command, capture_output=True, text=True, env=environment, timeout=timeout_s + 60)


def snakemake(root: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """The workflow in ``root`` on two cores (``env`` adds to the environment)."""
    return run_snakemake(root, "-j2", *args, env=env)
