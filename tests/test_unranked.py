"""An adapter that cannot run the viewpoint test is listed as not ranked, in a real run.

The adapter comes from a separate distribution (an entry point of ``placebench.adapters``, found
on PYTHONPATH) and needs images 64 pixels wide, so the 48-pixel crops of the viewpoint test and
the offset40 view are not run for it.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import pandas as pd
from workflow_helpers import TINY_BENCHMARK, make_project, run_snakemake
from plugin_helpers import install_plugin

ADAPTER = textwrap.dedent('''
    from dataclasses import dataclass

    import numpy as np

    from placebench.adapters import DistanceAdapter


    @dataclass(frozen=True)
    class WideParams:
        pass


    class WideSAD(DistanceAdapter):
        """Sum of absolute differences that refuses images narrower than 64 pixels."""

        name = "wide-sad"
        label = "Wide SAD"
        Params = WideParams
        variants = {"wide-sad": {}}
        min_size = (64, 1)

        def distance_matrix(self, db, query):
            a = db.reshape(len(db), -1).astype(np.float32)
            b = query.reshape(len(query), -1).astype(np.float32)
            return np.abs(a[:, None, :] - b[None, :, :]).sum(axis=2).astype(np.float32)
''')


def install_adapter(site: Path) -> None:
    install_plugin(site, "wide_sad", ADAPTER, distribution="wide-sad",
                   entry_points={"placebench.adapters": {"wide-sad": "wide_sad:WideSAD"}})


def test_adapter_without_crop_results_is_not_ranked(tmp_path):
    site = tmp_path / "site"
    install_adapter(site)
    benchmark = {**TINY_BENCHMARK, "adapters": ["sad", "wide-sad"],
                 "protocols": {"seasons": TINY_BENCHMARK["protocols"]["seasons"]}}
    benchmark.pop("loop_closure")
    root = make_project(tmp_path / "project", benchmark=benchmark, duration_s=30)
    result = run_snakemake(root, "-j2", "all", env={"PYTHONPATH": str(site)})
    assert result.returncode == 0, result.stderr[-4000:]
    metrics = pd.read_csv(root / "results/tables/tiny/metrics.csv")
    wide = metrics[metrics["adapter"] == "wide-sad"]
    assert set(wide["view"]) == {"full"}  # every other view is narrower than 64 pixels
    assert (wide["n_matched"] > 0).all()
    board = pd.read_csv(root / "reports/tiny/leaderboard.csv")
    assert list(board["adapter"]) == ["sad"]
    report = (root / "reports/tiny/report.md").read_text()
    section = report.split("## Not ranked", 1)[1].split("\n## ", 1)[0]
    assert "wide-sad: missing summer-dusk:crop48-s0" in section and "summer-winter:crop48-s6" in section
