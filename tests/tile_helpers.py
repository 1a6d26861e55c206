"""Small workflow projects for the tile and SLURM tests, and reading what Snakemake did."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import yaml
from workflow_helpers import TINY_BENCHMARK

MINI_BENCHMARK = {
    **{key: value for key, value in TINY_BENCHMARK.items() if key != "loop_closure"},
    "name": "mini",
    "title": "Mini embedded route",
    "description": "The embedded dataset, 30 s per traversal.",
    "protocols": {
        "seasons": {"kind": "season_pairs", "ranked": True, "pairs": [["summer", "winter"]]},
        "alternate": {"kind": "alternate_split", "traversal": "summer", "fps": 12, "step_s": 3, "offsets": ["1/2"]},
    },
    "adapters": ["seqslam", "sad"],
}


def make_mini_project(root: Path, dataset: Path, *, tile_size: int, benchmark: dict = MINI_BENCHMARK) -> Path:
    """A project folder with the mini benchmark, the given tile size and a copy of ``dataset``."""
    (root / "config").mkdir(parents=True)
    (root / "benchmarks").mkdir()
    (root / "benchmarks" / "mini.yaml").write_text(yaml.safe_dump(benchmark, sort_keys=False))
    config = {
        "benchmarks": ["benchmarks/mini.yaml"],
        "data": {"embedded": "resources/embedded"},
        "embedded": {"seed": 7, "duration_s": 30},
        "reports": "reports",
        "tiles": {"size": tile_size},
    }
    (root / "config" / "config.yaml").write_text(yaml.safe_dump(config))
    shutil.copytree(dataset, root / "resources" / "embedded")
    return root


def set_tile_size(root: Path, size: int) -> None:
    path = root / "config" / "config.yaml"
    config = yaml.safe_load(path.read_text())
    config["tiles"] = {"size": size}
    path.write_text(yaml.safe_dump(config))


def table_files(root: Path) -> list[Path]:
    """Every table the workflow writes (results/tables and the reports' CSV and Parquet), relative."""
    found = [p for p in (root / "results" / "tables").rglob("*") if p.is_file()]
    found += [p for p in (root / "reports").rglob("*") if p.suffix in (".csv", ".parquet")]
    return sorted(p.relative_to(root) for p in found)


def differing_tables(first: Path, second: Path) -> list[str]:
    """Tables that are not byte-identical between two projects (or missing in one); [] if none."""
    names = set(table_files(first)) | set(table_files(second))
    return sorted(str(n) for n in names
                  if not ((first / n).is_file() and (second / n).is_file()
                          and (first / n).read_bytes() == (second / n).read_bytes()))


_JOB = re.compile(r"^(?:local)?(?:rule|checkpoint) (?P<rule>\w+):\n(?P<body>(?:    .*\n)*)", re.MULTILINE)


def executed_outputs(log: str, rule: str) -> list[str]:
    """Output files of the jobs of ``rule`` that Snakemake started, from its log."""
    outputs = []
    for job in _JOB.finditer(log):
        if job.group("rule") != rule:
            continue
        for line in job.group("body").splitlines():
            if line.strip().startswith("output:"):
                outputs.extend(part.strip() for part in line.split(":", 1)[1].split(","))
    return outputs
