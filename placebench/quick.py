"""``placebench evaluate``: a full report of one database/query pair of image folders without a
benchmark definition. It writes one (a benchmark ``quick`` with traversals ``db`` and ``query``
and one season-pair protocol ``pair``) and a configuration into a work folder, runs the
workflow there with the same rules and code as any benchmark, and copies the report and tables
into the output folder, which then holds only complete results.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from placebench.atomic import write_text
from placebench.errors import InputError

#: Ground-truth formats by file suffix (``--ground-truth-format`` overrides).
FORMATS_BY_SUFFIX = {".csv": "csv", ".npy": "vpr-bench", ".npz": "vpr-tutorial"}
NAME = "quick"
PROTOCOL = "pair"


def ground_truth_spec(*, ground_truth: Path | None, fmt: str | None, tolerance_frames: int | None,
                      out_of_range: str = "refuse") -> dict:
    """The benchmark definition's ``ground_truth`` for a file (format from ``fmt`` or the suffix)
    or for frame-synchronised folders (``tolerance_frames``); exactly one of the two is given."""
    if (ground_truth is None) == (tolerance_frames is None):
        raise ValueError("give either a ground-truth file or a frame-sync tolerance")
    if tolerance_frames is not None:
        return {"kind": "frame_sync", "tolerance_frames": int(tolerance_frames)}
    ground_truth = Path(os.path.abspath(ground_truth))  # absolute as given: errors name the user's path
    if not ground_truth.is_file():
        raise InputError(ground_truth, "ground-truth file not found")
    fmt = fmt or FORMATS_BY_SUFFIX.get(ground_truth.suffix.lower())
    if fmt is None:
        raise InputError(ground_truth, f"cannot tell the ground-truth format from the suffix "
                                       f"{ground_truth.suffix!r}; give --ground-truth-format")
    spec = {"kind": "pairs", "file": str(ground_truth), "format": fmt}
    if fmt == "vpr-bench":
        spec["out_of_range"] = out_of_range
    return spec


def quick_benchmark(db_dir: Path, query_dir: Path, *, ground_truth: dict, adapters: list[str],
                    order: str = "number") -> dict:
    """The benchmark definition of one pair of image folders (absolute paths)."""
    return {
        "name": NAME,
        "title": f"{Path(db_dir).name} against {Path(query_dir).name}",
        "description": f"Database {Path(os.path.abspath(db_dir))}, query {Path(os.path.abspath(query_dir))}.",
        "dataset": NAME,
        "traversals": {"db": {"images": str(Path(os.path.abspath(db_dir))), "order": order},
                       "query": {"images": str(Path(os.path.abspath(query_dir))), "order": order}},
        "ground_truth": ground_truth,
        "protocols": {PROTOCOL: {"kind": "season_pairs", "pairs": [["db", "query"]], "ranked": True}},
        "adapters": list(adapters),
    }


def check_ground_truth_file(spec: dict, *, db_dir: Path, query_dir: Path, order: str = "number") -> None:
    """Read the ground-truth file once against the folders' image counts, so that its defects are
    reported (or, clipped, warned of) before any frame is extracted."""
    from placebench.data.images import image_files
    from placebench.truth.gtfiles import read_pairs_file

    read_pairs_file(spec["file"], fmt=spec["format"], n_db=len(image_files(db_dir, order=order)),
                    n_query=len(image_files(query_dir, order=order)), out_of_range=spec.get("out_of_range", "refuse"))


def snakefile() -> Path:
    """The project's Snakefile (beside the ``placebench`` package in a checkout)."""
    path = Path(__file__).resolve().parents[1] / "Snakefile"
    if not path.is_file():
        raise InputError(path, "the workflow's Snakefile is not beside the placebench package")
    return path


def evaluate_pair(db_dir: Path, query_dir: Path, *, ground_truth: dict, adapters: list[str], out: Path,
                  work: Path | None = None, cores: int = 1, order: str = "number") -> Path:
    """Run the workflow on one pair and copy ``report.md``, ``report.html`` and the tables to ``out``.

    ``work`` (default ``out`` + ``.work``) keeps the workflow's files, so a second run reuses them.
    Returns ``out``; raises InputError with the workflow's last lines when it fails.
    """
    from placebench.protocols.benchmark import load_benchmark

    out = Path(out)
    work = Path(work) if work is not None else out.with_name(out.name + ".work")
    (work / "benchmarks").mkdir(parents=True, exist_ok=True)
    (work / "config").mkdir(exist_ok=True)
    definition = work / "benchmarks" / f"{NAME}.yaml"
    write_text(yaml.safe_dump(quick_benchmark(db_dir, query_dir, ground_truth=ground_truth, adapters=adapters,
                                              order=order), sort_keys=False), definition)
    load_benchmark(definition)  # a bad adapter name is reported before the workflow starts
    if ground_truth["kind"] == "pairs":
        check_ground_truth_file(ground_truth, db_dir=db_dir, query_dir=query_dir, order=order)
    config = {"benchmarks": [f"benchmarks/{NAME}.yaml"], "data": {NAME: "/"}, "reports": "reports"}
    write_text(yaml.safe_dump(config), work / "config" / "config.yaml")
    command = [str(Path(sys.executable).parent / "snakemake"), "-s", str(snakefile()), "--directory", str(work),
               f"-j{int(cores)}", "all"]
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if result.returncode != 0:
        raise InputError(work, f"the workflow failed:\n{result.stderr[-3000:]}")
    staging = out.with_name(f".{out.name}.partial")
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(work / "reports" / NAME, staging)
    shutil.copytree(work / "results" / "tables" / NAME, staging / "tables")
    shutil.rmtree(out, ignore_errors=True)
    staging.rename(out)
    return out
