"""The command line imports only what the chosen subcommand needs: ``placebench --help`` no numerical
library, ``placebench match`` none of the table, plotting or scientific libraries (pandas, pyarrow,
matplotlib, scipy), which would cost more start-up time than the matching itself on small inputs."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import numpy as np

HEAVY = ("pandas", "pyarrow", "matplotlib", "scipy", "snakemake", "jsonschema")


def imported_after(code: str) -> set[str]:
    """The top-level modules a fresh interpreter holds after running ``code``."""
    script = f"import sys\n{code}\nimport json; print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}})))"
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    return set(json.loads(result.stdout.splitlines()[-1]))


def test_help_imports_no_numerical_library():
    modules = imported_after("from placebench.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass")
    assert "placebench" in modules
    assert not modules & {"numpy", "cv2", *HEAVY}, sorted(modules & {"numpy", "cv2", *HEAVY})


def test_match_imports_no_table_plotting_or_scientific_library(tmp_path):
    rng = np.random.default_rng(0)
    for side in ("db", "q"):
        (tmp_path / side).mkdir()
        for i in range(12):
            assert cv2.imwrite(str(tmp_path / side / f"images-{i:05d}.png"), rng.integers(0, 256, (32, 64), np.uint8))
    out = tmp_path / "m.csv"
    args = ["match", "seqslam", str(tmp_path / "db"), str(tmp_path / "q"), "-o", str(out)]
    modules = imported_after(f"from placebench.cli import main\nassert main({json.dumps(args)}) == 0")
    assert out.read_text().startswith("query_index,matched_db_index,score\n")
    assert {"numpy", "cv2"} <= modules
    assert not modules & set(HEAVY), sorted(modules & set(HEAVY))


def test_the_help_of_a_plotting_stage_imports_no_numerical_library():
    modules = imported_after("from placebench.cli import main\ntry:\n    main(['example-matches', '--help'])\n"
                             "except SystemExit:\n    pass")
    assert not modules & {"numpy", "cv2", *HEAVY}, sorted(modules & {"numpy", "cv2", *HEAVY})
