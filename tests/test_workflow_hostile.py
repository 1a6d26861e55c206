"""The workflow against broken adapters and missing data, through real Snakemake runs on the
30-second embedded dataset: a broken adapter fails its own jobs with a message naming the adapter,
the case and the fault, writes no matches, and the other adapters still run."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
import yaml
from tile_helpers import MINI_BENCHMARK, make_mini_project
from workflow_helpers import make_project, snakemake
from plugin_helpers import install_plugin

BROKEN = textwrap.dedent('''
    """Adapters that break the contract, each in one way."""
    from dataclasses import dataclass

    import numpy as np
    from scipy.spatial.distance import cdist

    from placebench.adapters import DistanceAdapter, Matcher, Matches


    @dataclass(frozen=True)
    class NoParams:
        pass


    def l1(db, query):
        return cdist(db.reshape(len(db), -1).astype(np.float32), query.reshape(len(query), -1).astype(np.float32),
                     metric="cityblock").astype(np.float32)


    class NaNDistances(DistanceAdapter):
        name, label, Params, variants = "nan-dist", "NaN", NoParams, {"nan-dist": {}}

        def distance_matrix(self, db, query):
            return np.full((len(db), len(query)), np.nan, np.float32)


    class NegativeInfinity(DistanceAdapter):
        name, label, Params, variants = "neginf-dist", "-inf", NoParams, {"neginf-dist": {}}

        def distance_matrix(self, db, query):
            d = l1(db, query)
            d[0, :] = -np.inf
            return d


    class Bytes(DistanceAdapter):
        name, label, Params, variants = "uint8-dist", "uint8", NoParams, {"uint8-dist": {}}

        def distance_matrix(self, db, query):
            return np.minimum(l1(db, query) / 1000, 255).astype(np.uint8)


    class Transposed(DistanceAdapter):
        name, label, Params, variants = "transposed-dist", "transposed", NoParams, {"transposed-dist": {}}

        def distance_matrix(self, db, query):
            return np.ascontiguousarray(l1(db, query).T)


    class Random(DistanceAdapter):
        name, label, Params, variants = "random-dist", "random", NoParams, {"random-dist": {}}

        def distance_matrix(self, db, query):
            return np.random.default_rng().random((len(db), len(query)), dtype=np.float32)


    class Mutating(DistanceAdapter):
        name, label, Params, variants = "mutating-dist", "mutating", NoParams, {"mutating-dist": {}}

        def distance_matrix(self, db, query):
            db[:, 0, 0] = 0
            return l1(db, query)


    class TupleMatcher(Matcher):
        name, label, Params, variants = "tuple-matcher", "tuple", NoParams, {"tuple-matcher": {}}

        def match(self, db, query):
            return np.zeros(len(query), np.int64), np.zeros(len(query))


    class OutOfRange(Matcher):
        name, label, Params, variants = "range-matcher", "range", NoParams, {"range-matcher": {}}

        def match(self, db, query):
            return Matches(np.full(len(query), len(db), np.int64), np.zeros(len(query)))
''')

FAULTS = {
    "nan-dist": "non-finite distances",
    "neginf-dist": "non-finite distances",
    "uint8-dist": "uint8 values, expected float32",
    "transposed-dist": "transposed?",
    "random-dist": "not reproducible",
    "mutating-dist": "read-only",
    "tuple-matcher": "match returned tuple, not placebench.adapters.Matches",
    "range-matcher": "lies outside -1 .. ",
}


def install_broken_adapters(site: Path) -> dict[str, str]:
    """A package of broken adapters, registered through an entry point; the environment that finds it."""
    classes = ["NaNDistances", "NegativeInfinity", "Bytes", "Transposed", "Random", "Mutating", "TupleMatcher",
               "OutOfRange"]
    return install_plugin(site, "brokenvpr", BROKEN, package=True,
                          entry_points={"placebench.adapters": {c.lower(): f"brokenvpr:{c}" for c in classes}})


def test_broken_adapters_fail_their_own_jobs_and_the_others_run(embedded_mini_dataset, tmp_path):
    benchmark = {**MINI_BENCHMARK, "protocols": {"seasons": MINI_BENCHMARK["protocols"]["seasons"]},
                 "adapters": ["sad", *FAULTS]}
    # tiles of 20 frames: off-diagonal tiles are not square, so a transposed block has the wrong shape
    root = make_mini_project(tmp_path / "project", embedded_mini_dataset, tile_size=20, benchmark=benchmark)
    env = install_broken_adapters(tmp_path / "site")
    result = snakemake(root, "all", env=env)
    output = result.stdout + result.stderr
    assert result.returncode != 0, output[-3000:]
    matches = root / "results" / "matches" / "mini" / "seasons" / "summer-winter"
    assert len(list((matches / "sad").glob("*.parquet"))) == 7, "the good adapter must still run every view"
    for adapter, fault in FAULTS.items():
        assert not (matches / adapter).exists() or not list((matches / adapter).glob("*.parquet")), adapter
        named = [line for line in output.splitlines() if f"adapter '{adapter}'" in line]
        assert named, f"no message names adapter {adapter!r}:\n{output[-3000:]}"
        assert any("mini/seasons/summer-winter" in line and fault in line for line in named), (adapter, named)
    assert not (root / "reports" / "mini" / "report.md").exists()


def test_a_run_where_no_benchmark_can_run_fails_and_says_why(tmp_path):
    root = make_project(tmp_path / "project")
    config_path = root / "config" / "config.yaml"
    config = yaml.safe_load(config_path.read_text())
    bench_path = root / "benchmarks" / "tiny.yaml"
    bench = yaml.safe_load(bench_path.read_text())
    bench["dataset"] = "elsewhere"
    bench_path.write_text(yaml.safe_dump(bench))
    config["data"]["elsewhere"] = str(tmp_path / "no-such-folder")
    config_path.write_text(yaml.safe_dump(config))
    result = snakemake(root, "all")
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "no benchmark can run" in output and "no-such-folder" in output and "does not exist" in output
    assert not (root / "results").exists()


def write_folder_dataset(folder: Path) -> None:
    """Two image folders of one route, a copy with a zero-byte PNG, and a truncated web MP4."""
    import cv2
    import subprocess

    from placebench.adapters.testing import synthetic_route
    from placebench.data.frames import ffmpeg_exe

    images = synthetic_route(24, seed=5)
    for name in ("day", "night", "broken"):
        (folder / name).mkdir(parents=True)
        for i, image in enumerate(images):
            assert cv2.imwrite(str(folder / name / f"img{i}.png"), image)
    (folder / "broken" / "img7.png").write_bytes(b"")
    web = folder / "web.mp4"
    subprocess.run([ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-f", "lavfi", "-i",
                    "testsrc2=size=160x90:rate=25", "-t", "30", "-c:v", "libx264", "-preset", "superfast",
                    "-movflags", "+faststart", str(web)], check=True)
    data = web.read_bytes()
    (folder / "cut.mp4").write_bytes(data[: len(data) // 2])


FOLDER_BENCHMARK = {
    "name": "folders",
    "title": "Image folders",
    "dataset": "folders",
    "traversals": {"day": {"images": "day"}, "night": {"images": "night"}, "broken": {"images": "broken"},
                   "cut": {"video": "cut.mp4"}},
    "ground_truth": {"kind": "frame_sync", "tolerance_frames": 1},
    "protocols": {"pairs": {"kind": "season_pairs", "pairs": [["day", "night"], ["day", "broken"], ["day", "cut"]]}},
    "adapters": ["sad"],
}


def make_folder_project(root: Path, benchmark: dict) -> Path:
    (root / "config").mkdir(parents=True)
    (root / "benchmarks").mkdir()
    (root / "benchmarks" / "folders.yaml").write_text(yaml.safe_dump(benchmark, sort_keys=False))
    write_folder_dataset(root / "data")
    config = {"benchmarks": ["benchmarks/folders.yaml"], "data": {"embedded": None, "folders": "data"},
              "reports": "reports"}
    (root / "config" / "config.yaml").write_text(yaml.safe_dump(config))
    return root


def test_bad_data_files_fail_their_jobs_naming_the_file(tmp_path):
    root = make_folder_project(tmp_path / "project", FOLDER_BENCHMARK)
    result = snakemake(root, "all")
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "data/broken/img7.png: is an empty file (0 bytes), not an image" in output
    assert "data/cut.mp4: the video is damaged: frames decode up to" in output
    frames = root / "results" / "frames" / "folders"
    assert (frames / "day" / "1fps.parquet").is_file() and (frames / "night" / "1fps.parquet").is_file()
    assert not (frames / "broken").exists() or not list((frames / "broken").iterdir())
    assert not (frames / "cut").exists() or not list((frames / "cut").iterdir())
    assert (root / "results" / "matches" / "folders" / "pairs" / "day-night" / "sad" / "full.parquet").is_file()


@pytest.mark.parametrize("change, message", [
    ({"frames": {"width": 48, "height": 32}}, "frames.width 48 is too narrow for view 'crop48-s0'"),
    ({"protocols": {"pairs": {"kind": "season_pairs", "pairs": [["day", "day"]]}}},
     "pairs traversal 'day' with itself"),
])
def test_definitions_refused_at_load_before_any_job(tmp_path, change, message):
    root = make_folder_project(tmp_path / "project", {**FOLDER_BENCHMARK, **change})
    result = snakemake(root, "all")
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "benchmarks/folders.yaml" in output and message in output
    assert not (root / "results").exists()
