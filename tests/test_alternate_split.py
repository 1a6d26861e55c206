"""Garforth and Webb's alternate-frame split: every source frame at the native rate, by frame number."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import yaml

from placebench.data.frametable import FrameTable, read_frame_table, write_frame_table
from placebench.errors import InputError
from placebench.pipeline import build_case, extract_traversal
from placebench.protocols.benchmark import load_benchmark
from placebench.truth.groundtruth import read_ground_truth

REPO = Path(__file__).resolve().parents[1]
#: The GoPro clip's rate, 29.97 fps, exactly: a source frame n is shown at n * 1001 / 30000 s.
NTSC = Fraction(30000, 1001)


def build(bench, case, frames: Path, out: Path):
    outs = {k: out / f"{k}.parquet" for k in ("db", "query", "gt")}
    build_case(bench, case, db_frames=frames, query_frames=frames, out_db=outs["db"], out_query=outs["query"],
               out_gt=outs["gt"])
    return read_frame_table(outs["db"]), read_frame_table(outs["query"]), read_ground_truth(outs["gt"])


@pytest.fixture(scope="module")
def gopro_frames(shared_dir, tmp_path_factory):
    bench = load_benchmark(REPO / "benchmarks" / "gopro-clip.yaml")
    out = tmp_path_factory.mktemp("gopro") / "native.parquet"
    extract_traversal(bench, "clip", "native", data_dir=shared_dir / "data" / "video", out=out)
    return bench, out


def test_gopro_split_takes_source_frames_at_the_native_rate(gopro_frames, tmp_path):
    bench, frames = gopro_frames
    table = read_frame_table(frames)
    # 10.5 s at 29.97 fps: every decoded frame, numbered from 0
    assert len(table) == 315
    np.testing.assert_array_equal(table.frame_index, np.arange(315))
    cases = {case.pair: case for case in bench.cases()}
    assert set(cases) == {"clip-o1of6", "clip-o1of3", "clip-o1of2", "clip-o2of3", "clip-o5of6"}
    # step 90 source frames; offset 1/6 of it is 15 frames, 1/2 is 45 (query 270 + 45 = 315 is past the
    # last frame, 314), 5/6 is 75
    for pair, offset, db_frames in (("clip-o1of6", 15, [0, 90, 180, 270]), ("clip-o1of3", 30, [0, 90, 180, 270]),
                                    ("clip-o1of2", 45, [0, 90, 180]), ("clip-o5of6", 75, [0, 90, 180])):
        db, query, gt = build(bench, cases[pair], frames, tmp_path / pair)
        np.testing.assert_array_equal(db.frame_index, db_frames)
        np.testing.assert_array_equal(query.frame_index, np.array(db_frames) + offset)
        expected_db_s = [float(n / NTSC) for n in db_frames]
        np.testing.assert_allclose(db.timestamp_s, expected_db_s, rtol=0, atol=1e-6)
        # the query is offset/step of 3.003 s after its database frame: 0.5005 s at 1/6, not 0.434 s
        np.testing.assert_allclose(query.timestamp_s - db.timestamp_s, float(offset / NTSC), rtol=0, atol=1e-6)
        np.testing.assert_array_equal(gt.reference_db, np.arange(len(db_frames)))
        assert gt.tolerance["step_frames"] == 90 and gt.tolerance["offset_frames"] == offset


def definition(tmp_path, **protocol):
    raw = {
        "name": "clip", "title": "Clip", "dataset": "d", "traversals": {"clip": {"video": "clip.mp4"}},
        "ground_truth": {"kind": "frame_sync", "tolerance_frames": 0},
        "protocols": {"alt": {"kind": "alternate_split", "traversal": "clip", "fps": "native", "offsets": ["1/6"],
                              **protocol}},
        "adapters": ["sad"],
    }
    path = tmp_path / "clip.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_benchmark(path)


def native_table(n: int, fps: float) -> FrameTable:
    return FrameTable(images=np.zeros((n, 32, 64), np.uint8), frame_index=np.arange(n, dtype=np.int64),
                      timestamp_s=np.arange(n) / fps, source_sha256=np.array(["0" * 64] * n, dtype=object),
                      recipe={"source": "clip.mp4", "source_fps": fps})


def test_step_in_seconds_is_converted_exactly(tmp_path):
    bench = definition(tmp_path, step_s=3.6)  # 3.6 s at 25 fps = 90 frames, 1/6 = 15
    write_frame_table(native_table(150, 25.0), tmp_path / "frames.parquet")
    db, query, _ = build(bench, bench.cases()[0], tmp_path / "frames.parquet", tmp_path / "case")
    np.testing.assert_array_equal(db.frame_index, [0, 90])
    np.testing.assert_array_equal(query.frame_index, [15, 105])


def test_step_that_is_not_a_whole_number_of_frames_is_refused(tmp_path):
    bench = definition(tmp_path, step_s=3)  # 3 s at 29.97 fps is 89.91 frames
    write_frame_table(native_table(200, 29.97), tmp_path / "frames.parquet")
    with pytest.raises(InputError, match="89.91 frames, not a whole number; give step_frames"):
        build(bench, bench.cases()[0], tmp_path / "frames.parquet", tmp_path / "case")
    assert not (tmp_path / "case").exists() or not any((tmp_path / "case").iterdir())


def test_schema_allows_the_native_rate_and_a_step_in_frames(tmp_path):
    bench = definition(tmp_path, step_frames=90)
    case = bench.cases()[0]
    assert (case.rate, case.step_frames, case.offset) == ("native", 90, Fraction(1, 6))
    with pytest.raises(InputError, match="invalid benchmark definition"):
        definition(tmp_path, step_frames=90, step_s=3)
