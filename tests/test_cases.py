"""Building evaluation cases: frame-synchronised folders must hold the same frames."""

import numpy as np
import pandas as pd
import pytest
import yaml

from placebench.data.frametable import FrameTable, read_frame_table, write_frame_table
from placebench.errors import InputError
from placebench.pipeline import build_case
from placebench.protocols.benchmark import load_benchmark
from placebench.truth.groundtruth import read_ground_truth


def table(indices, source):
    n = len(indices)
    return FrameTable(
        images=np.zeros((n, 32, 64), np.uint8),
        frame_index=np.asarray(indices, np.int64),
        timestamp_s=np.full(n, np.nan),
        source_sha256=np.array(["0" * 64] * n, dtype=object),
        recipe={"source": source},
    )


@pytest.fixture
def synced(tmp_path):
    definition = {
        "name": "synced", "title": "Synced", "dataset": "d",
        "traversals": {"summer": {"images": "summer"}, "winter": {"images": "winter"}},
        "ground_truth": {"kind": "frame_sync", "tolerance_frames": 10},
        "protocols": {"seasons": {"kind": "season_pairs", "pairs": "all"}},
        "adapters": ["sad"],
    }
    path = tmp_path / "synced.yaml"
    path.write_text(yaml.safe_dump(definition, sort_keys=False))
    return load_benchmark(path)


def build(bench, tmp_path, db, query):
    write_frame_table(db, tmp_path / "db_in.parquet")
    write_frame_table(query, tmp_path / "q_in.parquet")
    outs = {k: tmp_path / "case" / f"{k}.parquet" for k in ("db", "query", "gt")}
    build_case(bench, bench.cases()[0], db_frames=tmp_path / "db_in.parquet", query_frames=tmp_path / "q_in.parquet",
               out_db=outs["db"], out_query=outs["query"], out_gt=outs["gt"])
    return outs


def test_frame_sync_case_within_one_position(synced, tmp_path):
    outs = build(synced, tmp_path, table([10, 20, 30, 40], "summer"), table([10, 20, 30, 40], "winter"))
    gt = read_ground_truth(outs["gt"])
    assert [list(gt.true_matches(q)) for q in range(4)] == [[0, 1], [0, 1, 2], [1, 2, 3], [2, 3]]


def test_season_lacking_frames_is_named_with_the_count(synced, tmp_path):
    with pytest.raises(InputError, match=r"winter: lacks 2 frame indices that summer has \(first: 20, 40\)"):
        build(synced, tmp_path, table([10, 20, 30, 40], "summer"), table([10, 30], "winter"))
    assert not (tmp_path / "case").exists() or not any((tmp_path / "case").iterdir())


def test_position_case_leaves_out_frames_without_a_position(tmp_path):
    definition = {
        "name": "gps", "title": "GPS", "dataset": "d",
        "traversals": {"summer": {"video": "s.mp4", "gps": "s.csv"}, "winter": {"video": "w.mp4", "gps": "w.csv"}},
        "ground_truth": {"kind": "position", "radius_m": 15},
        "protocols": {"seasons": {"kind": "season_pairs", "pairs": [["summer", "winter"]]}},
        "adapters": ["sad"],
    }
    (tmp_path / "gps.yaml").write_text(yaml.safe_dump(definition, sort_keys=False))
    bench = load_benchmark(tmp_path / "gps.yaml")
    # four database frames 100 m apart along a meridian (about 0.0009 degrees), the second in a GPS gap;
    # three queries: at the first frame, in a gap (unknown truth), and at the fourth frame
    lat = np.array([60.0, np.nan, 60.0018, 60.0027])
    positions = {"db": lat, "query": np.array([60.0, np.nan, 60.0027])}
    for side, values in positions.items():
        pd.DataFrame({"frame_index": np.arange(len(values)), "timestamp_s": np.arange(len(values), dtype=float),
                      "lat_deg": values, "lon_deg": np.where(np.isnan(values), np.nan, 10.0)}
                     ).to_parquet(tmp_path / f"{side}_pos.parquet")
    write_frame_table(table([0, 1, 2, 3], "summer"), tmp_path / "db_in.parquet")
    write_frame_table(table([0, 1, 2], "winter"), tmp_path / "q_in.parquet")
    outs = {k: tmp_path / "case" / f"{k}.parquet" for k in ("db", "query", "gt")}
    build_case(bench, bench.cases()[0], db_frames=tmp_path / "db_in.parquet", query_frames=tmp_path / "q_in.parquet",
               db_positions=tmp_path / "db_pos.parquet", query_positions=tmp_path / "query_pos.parquet",
               out_db=outs["db"], out_query=outs["query"], out_gt=outs["gt"])
    db = read_frame_table(outs["db"])
    np.testing.assert_array_equal(db.frame_index, [0, 2, 3])  # the frame in the gap is never a candidate
    gt = read_ground_truth(outs["gt"])
    assert gt.counts["db_without_position"] == 1
    np.testing.assert_array_equal(gt.known(), [True, False, True])
    assert [gt.true_matches(q).tolist() for q in range(3)] == [[0], [], [2]]
    np.testing.assert_array_equal(gt.reference_db, [0, -1, 2])
