"""The workflow's stages: every rule runs one ``placebench`` stage as a shell command that writes its
log, every stage is a subcommand with ``--help``, ``snakemake --lint`` finds nothing but the
advice to give each rule a conda environment, and a stage given bad input names the file, exits
non-zero and writes nothing."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from placebench.cli import build_parser
from workflow_helpers import REPO, make_project, snakemake_command

SCRIPT = shutil.which("placebench", path=str(Path(sys.executable).parent))
RULE_FILES = [REPO / "Snakefile", *sorted((REPO / "workflow" / "rules").glob("*.smk"))]
RULE = re.compile(r"^(?:rule|checkpoint) (\w+):\n((?:[ \t]+.*\n|\n)*)", re.MULTILINE)
#: A rule defined in a loop, one per benchmark and protocol: ``rule:`` with ``name: f"NAME_{...}"``.
NAMED_RULE = re.compile(r'^( +)rule:\n +name:\n +f"([a-z_]+?)_\{.*\n((?:\1 +.*\n|\n)*)', re.MULTILINE)
#: Directives a rule body may hold besides its shell command (never run:, script: or a lambda).
SHELL_COMMAND = re.compile(r'^\s+shell:\n\s+"\{params\.cli\} ([a-z-]+) ', re.MULTILINE)
LOGGED = "> {log:q} 2>&1\"\n"


def rules() -> dict[str, str]:
    """Rule name -> its body, of every rule of the workflow but the target rule ``all``."""
    found = {}
    for path in RULE_FILES:
        text = path.read_text()
        for name, body in RULE.findall(text):
            found[name] = body
        for _, name, body in NAMED_RULE.findall(text):
            found[name] = body
    found.pop("all")
    return found


def subcommands() -> set[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return set(action.choices)


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    command = [SCRIPT] if SCRIPT else [sys.executable, "-m", "placebench.cli"]
    return subprocess.run([*command, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_the_workflow_has_the_rules_of_every_stage():
    assert set(rules()) == {
        "embedded_dataset", "embedded_training", "frames", "frames_input", "positions", "case", "fit", "describe",
        "tile_plan", "tile", "adapter", "evaluate",
        "collect_metrics", "report", "route_map", "pair_matrix", "loop_closure", "example_matches", "costs", "bundle",
        "site",
    }


@pytest.mark.parametrize("name", sorted(rules()))
def test_every_rule_runs_one_placebench_stage_and_writes_its_log(name):
    body = rules()[name]
    assert "run:" not in body and "script:" not in body and "lambda" not in body, body
    command = SHELL_COMMAND.search(body)
    assert command, f"rule {name} is not a shell rule running {{params.cli}} STAGE:\n{body}"
    assert command.group(1) in subcommands()
    assert re.search(r"^ +cli=PLACEBENCH,$", body, re.MULTILINE), body
    assert body.rstrip(" \n").endswith(LOGGED.rstrip("\n")), body
    assert "    log:\n" in body


STAGES = sorted({found.group(1) for body in rules().values() if (found := SHELL_COMMAND.search(body))})


@pytest.mark.parametrize("name", STAGES)
def test_every_stage_has_help(name):
    result = run_cli(name, "--help")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"usage: placebench {name} ")


def test_lint_finds_nothing_but_the_advice_to_give_rules_an_environment(tmp_path):
    root = make_project(tmp_path / "project")
    result = subprocess.run(snakemake_command(root, "--lint"), capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    output = result.stdout + result.stderr
    lints = re.findall(r"^    \* (.*)$", output, re.MULTILINE)
    assert lints, output  # the advice on environments is always given: the lint did run
    assert set(lints) == {"Specify a conda environment or container for each rule.:"}, output
    assert "Lints for snakefile" not in output, output


# -- bad input -------------------------------------------------------------------------------------


@pytest.fixture()
def definition(tmp_path) -> Path:
    """A benchmark definition of the embedded dataset's layout, with its data folder."""
    from workflow_helpers import TINY_BENCHMARK

    (tmp_path / "data").mkdir()
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY_BENCHMARK, sort_keys=False))
    return path


def assert_refused(result: subprocess.CompletedProcess, *fragments: str) -> None:
    assert result.returncode == 1, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.stderr.startswith("placebench "), result.stderr
    for fragment in fragments:
        assert fragment in result.stderr, result.stderr


def test_frames_of_a_traversal_the_definition_lacks_names_the_definition(definition, tmp_path):
    out = tmp_path / "frames.parquet"
    result = run_cli("frames", definition, "--data", tmp_path / "data", "--traversal", "spring", "--rate", "1fps",
                     "--out", out)
    assert_refused(result, str(definition), "no traversal 'spring'")
    assert not out.exists()


def test_a_stage_with_a_missing_input_names_it_and_writes_nothing(definition, tmp_path):
    out = tmp_path / "positions.parquet"
    missing = tmp_path / "summer.parquet"
    result = run_cli("positions", definition, "--data", tmp_path / "data", "--traversal", "summer",
                     "--frames", missing, "--gps", definition, "--out", out)
    assert_refused(result, str(missing), "does not exist")
    assert not out.exists()


def test_a_definition_that_does_not_load_is_named(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: broken\nframes: [not, a, mapping\n")
    (tmp_path / "data").mkdir()
    out = tmp_path / "frames.parquet"
    result = run_cli("frames", broken, "--data", tmp_path / "data", "--traversal", "summer", "--rate", "1fps",
                     "--out", out)
    assert_refused(result, str(broken))
    assert not out.exists()


def test_case_unknown_pair_names_the_definition(definition, tmp_path):
    frames = tmp_path / "frames.parquet"
    frames.write_bytes(b"")
    outs = {name: tmp_path / f"{name}.parquet" for name in ("db", "query", "gt", "soft")}
    result = run_cli("case", definition, "--data", tmp_path / "data", "--protocol", "seasons", "--pair",
                     "summer-spring", "--db-frames", frames, "--query-frames", frames,
                     *[word for name, path in outs.items() for word in (f"--out-{name}", path)])
    assert_refused(result, str(definition), "summer-spring")
    assert not any(path.exists() for path in outs.values())


def test_collect_metrics_of_a_part_that_is_not_a_table_names_it_and_writes_nothing(tmp_path):
    part = tmp_path / "case.metrics.parquet"
    part.write_text("not parquet")
    outs = {name: tmp_path / "tables" / f"{name}" for name in
            ("metrics.parquet", "metrics.csv", "curves.parquet", "curves.csv", "queries.parquet")}
    result = run_cli("collect-metrics", "--metrics", part, "--curves", part, "--queries", part,
                     "--out-metrics", outs["metrics.parquet"], "--out-metrics-csv", outs["metrics.csv"],
                     "--out-curves", outs["curves.parquet"], "--out-curves-csv", outs["curves.csv"],
                     "--out-queries", outs["queries.parquet"])
    assert_refused(result, str(part), "not a readable table")
    assert not any(path.exists() for path in outs.values())


def test_evaluate_case_of_a_ground_truth_that_is_not_one_names_it_and_writes_nothing(tmp_path):
    gt = tmp_path / "gt.parquet"
    gt.write_text("garbage")
    query = tmp_path / "query.parquet"
    query.write_text("garbage")
    matches = tmp_path / "full.parquet"
    matches.write_text("garbage")
    outs = [tmp_path / f"out.{kind}.parquet" for kind in ("metrics", "curves", "queries")]
    result = run_cli("evaluate-case", gt, "--query", query, "--run", "sad", "full", matches, "--case", "b/p/x",
                     "--out-metrics", outs[0], "--out-curves", outs[1], "--out-queries", outs[2])
    assert_refused(result, str(gt), "not a readable ground-truth file")
    assert not any(path.exists() for path in outs)


def test_evaluate_case_with_a_missing_matches_file_names_it(tmp_path):
    gt = tmp_path / "gt.parquet"
    gt.write_text("garbage")
    missing = tmp_path / "sad" / "full.parquet"
    out = tmp_path / "out.metrics.parquet"
    result = run_cli("evaluate-case", gt, "--query", gt, "--run", "sad", "full", missing, "--case", "b/p/x",
                     "--out-metrics", out, "--out-curves", tmp_path / "c", "--out-queries", tmp_path / "q")
    assert_refused(result, str(missing), "does not exist")
    assert not out.exists()


def test_tile_plan_of_a_file_that_is_not_a_frame_table_names_it(tmp_path):
    db = tmp_path / "db.parquet"
    db.write_text("garbage")
    out = tmp_path / "plan.json"
    result = run_cli("tile-plan", db, db, "--size", "64", "--out", out)
    assert_refused(result, str(db), "not a readable frame table")
    assert not out.exists()


def test_report_without_its_tables_names_the_missing_one(definition, tmp_path):
    metrics = tmp_path / "metrics.parquet"
    out = tmp_path / "report"
    result = run_cli("report", definition, "--data", tmp_path / "data", "--metrics", metrics, "--curves", metrics,
                     "--queries", metrics, "--out-dir", out)
    assert_refused(result, str(metrics), "does not exist")
    assert not out.exists()


def test_costs_with_runs_that_are_not_json_is_refused_with_exit_2(definition, tmp_path):
    out = tmp_path / "costs.json"
    result = run_cli("costs", definition, "--data", tmp_path / "data", "--runs", "{not json", "--views", "6",
                     "--out", out)
    assert result.returncode == 2, result.stderr
    assert "--runs is not JSON" in result.stderr and "Traceback" not in result.stderr
    assert not out.exists()
