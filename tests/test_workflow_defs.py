"""Views, view sets and protocols as data, through real Snakemake: a benchmark of 128x64 frames with
its own crop series runs end to end; a new protocol (one module, registered by an entry point) and
a new view set (in the definition alone) run with no other change."""

from __future__ import annotations

import hashlib
import json
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
from tile_helpers import MINI_BENCHMARK, executed_outputs, make_mini_project
from workflow_helpers import snakemake
from plugin_helpers import install_plugin

from placebench.data.frametable import read_frame_table
from placebench.truth.groundtruth import read_ground_truth

WIDE = {
    **MINI_BENCHMARK,
    "frames": {"fps": 1, "width": 128, "height": 64},
    # 96-column crops from column 16, the query's shifted right by 0, 4 and 8 pixels
    "views": {f"crop96-s{s}": {"db": [16, 112], "query": [16 + s, 112 + s]} for s in (0, 4, 8)},
    "view_sets": {"viewpoint": ["crop96-s0", "crop96-s4", "crop96-s8", "offset40"]},
    "protocols": {"seasons": {"kind": "season_pairs", "ranked": True, "pairs": [["summer", "winter"]]}},
    "adapters": ["sad", "seq(sad)"],
}


def _pixels_sha256(images: np.ndarray) -> str:
    digest = hashlib.sha256((",".join(map(str, images.shape)) + ";").encode())
    digest.update(np.ascontiguousarray(images).tobytes())
    return digest.hexdigest()


def test_a_128x64_benchmark_with_its_own_crop_series_runs_end_to_end(embedded_mini_dataset, tmp_path):
    # tiles of 16 frames: the tile jobs compute the declared views from their features
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=16, benchmark=WIDE)
    result = snakemake(root, "all")
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]
    assert executed_outputs(result.stdout + result.stderr, "tile"), "expected tile jobs"

    case = root / "results/cases/mini/seasons/summer-winter"
    db, query = read_frame_table(case / "db.parquet"), read_frame_table(case / "query.parquet")
    assert db.images.shape[1:] == query.images.shape[1:] == (64, 128)
    views = {"full", "crop96-s0", "crop96-s4", "crop96-s8", "offset40"}
    for adapter in ("sad", "seq-sad"):
        folder = root / f"results/matches/mini/seasons/summer-winter/{adapter}"
        assert {p.stem for p in folder.glob("*.parquet")} == views
        for name in views:
            matches = pd.read_parquet(folder / f"{name}.parquet")
            assert len(matches) == len(query.images), (adapter, name)
            assert matches["matched_db_index"].between(-1, len(db.images) - 1).all()

    # each side described through the windows its views see: offset40 at 128 columns is
    # round(0.4 * 128) = 51, so the database keeps 0..76 and the query 51..127
    # (features per traversal: the database side is summer's, the query side winter's)
    features = {"db": root / "results/features/mini/summer/1fps/sad",
                "query": root / "results/features/mini/winter/1fps/sad"}
    windows = {"db": {"full": None, "x16-112": (16, 112), "x0-77": (0, 77)},
               "query": {"full": None, "x16-112": (16, 112), "x20-116": (20, 116), "x24-120": (24, 120),
                         "x51-128": (51, 128)}}
    for side, table in (("db", db), ("query", query)):
        found = {p.stem for p in features[side].glob("*.npy") if not p.name.endswith(".frames.npy")}
        assert found == set(windows[side]), side
        for window, columns in windows[side].items():
            provenance = json.loads((features[side] / f"{window}.json").read_text())
            pixels = table.images if columns is None else table.images[:, :, columns[0]:columns[1]]
            assert provenance["frames_sha256"] == _pixels_sha256(pixels), (side, window)

    metrics = pd.read_csv(root / "results/tables/mini/metrics.csv")
    assert set(metrics["view"]) == views
    board = pd.read_csv(root / "reports/mini/leaderboard.csv")
    crop_columns = [c for c in board.columns if c.startswith("R@1 crop")]
    assert crop_columns == ["R@1 crop s0", "R@1 crop s4", "R@1 crop s8"]
    assert set(board["adapter"]) == {"sad", "seq-sad"}  # both ranked: every crop result is there
    crops = pd.read_csv(root / "reports/mini/crop_shift.csv")
    assert list(crops.columns) == ["adapter", "full", "crop96-s0", "crop96-s4", "crop96-s8"]
    report = (root / "reports/mini/report.md").read_text()
    assert "both sides cropped to 96x64 (database columns 16..111, 0-based)" in report
    assert "shifted right by 0, 4 and 8 pixels" in report
    assert (root / "site/index.html").is_file()


INTERLEAVE = '''
    """Interleaved frames of one traversal: even positions the database, odd positions the query."""

    import numpy as np

    from placebench.protocols import Protocol


    class Interleave(Protocol):
        kind = "interleave"
        properties = {"traversal": {"type": "string"}}
        required = ("traversal",)

        def cases(self, bench):
            from placebench.protocols.benchmark import Case, rate_token

            traversal = self.spec["traversal"]
            return [Case(self.name, f"{traversal}-interleaved", self.kind, traversal, traversal,
                         rate_token(bench.frames["fps"]))]

        def build(self, bench, case, inputs):
            from placebench.data.frametable import read_frame_table
            from placebench.protocols.cases import CaseData
            from placebench.truth.groundtruth import from_pairs

            table = read_frame_table(inputs["db_frames"])
            db, query = np.arange(0, len(table), 2), np.arange(1, len(table), 2)
            k = np.arange(len(query))
            after = k[k + 1 < len(db)]
            # query k (frame 2k + 1) lies between database k (frame 2k) and k + 1 (frame 2k + 2)
            gt = from_pairs(np.concatenate([k, after]), np.concatenate([k, after + 1]), n_db=len(db),
                            n_query=len(query), kind="interleave", reference_db=k)
            return CaseData(table.select(db), table.select(query), gt)

        def describe(self, bench):
            return f"Interleaved frames of {self.spec['traversal']}: even positions database, odd positions query."
'''


def install_protocol(site: Path) -> dict[str, str]:
    return install_plugin(site, "interleaving", textwrap.dedent(INTERLEAVE),
                          entry_points={"placebench.protocols": {"interleave": "interleaving:Interleave"}})


def test_a_protocol_in_one_module_and_a_view_set_in_the_definition_run_with_no_other_change(
        embedded_mini_dataset, tmp_path):
    benchmark = {
        **MINI_BENCHMARK,
        "views": {"left-half": {"db": {"fraction": [0, 0.5]}, "query": {"fraction": [0, 0.5]}},
                  "right-half": {"db": {"fraction": [0.5, 1]}, "query": {"fraction": [0.5, 1]}}},
        "view_sets": {"halves": ["left-half", "right-half"]},
        "protocols": {"seasons": {"kind": "season_pairs", "ranked": True, "pairs": [["summer", "winter"]]},
                      "interleaved": {"kind": "interleave", "traversal": "summer", "view_sets": ["halves"]}},
        "adapters": ["sad"],
    }
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=4096, benchmark=benchmark)
    result = snakemake(root, "reports/mini/report.md", env=install_protocol(tmp_path / "site"))
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]

    # the new protocol's case: summer's frames at 1 fps, even positions database, odd ones query
    n = len(read_frame_table(root / "results/frames/mini/summer/1fps.parquet").images)
    case = root / "results/cases/mini/interleaved/summer-interleaved"
    truth = read_ground_truth(case / "gt.parquet")
    n_db, n_query = (n + 1) // 2, n // 2
    assert (truth.n_db, truth.n_query) == (n_db, n_query)
    # every query has its two neighbours but the last when the traversal has an even number of frames
    assert len(truth.query_pos) == n_query + min(n_query, n_db - 1)
    assert len(read_frame_table(case / "query.parquet").images) == n_query

    # the new view set: the new protocol runs the full images and its halves only, the ranked one
    # the viewpoint test and the halves (every set where it names none)
    matches = root / "results/matches/mini"
    assert {p.stem for p in (matches / "interleaved/summer-interleaved/sad").glob("*.parquet")} == {
        "full", "left-half", "right-half"}
    assert {p.stem for p in (matches / "seasons/summer-winter/sad").glob("*.parquet")} == {
        "full", "crop48-s0", "crop48-s1", "crop48-s2", "crop48-s4", "crop48-s6", "offset40", "left-half", "right-half"}
    metrics = pd.read_csv(root / "results/tables/mini/metrics.csv")
    assert set(metrics[metrics["protocol"] == "interleaved"]["view"]) == {"full", "left-half", "right-half"}
    report = (root / "reports/mini/report.md").read_text()
    assert "## Protocol interleaved: every pair" in report
    assert "Interleaved frames of summer: even positions database, odd positions query." in report
