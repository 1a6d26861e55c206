"""Cost records: Snakemake's benchmark files read, summed per adapter, descriptor sizes, bad files named."""

from __future__ import annotations

import numpy as np
import pytest

from placebench.errors import InputError
from placebench.reporting.costs import adapter_cost, cpu_model, descriptor_bytes, encode_cost, read_job_benchmark

HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def _benchmark_file(path, seconds, rss):
    path.write_text(HEADER + f"{seconds}\t0:00:01\t{rss}\t900.1\t100.0\t120.0\t0.01\t0.02\t0.00\t1.50\n")
    return path


def test_jobs_are_summed_per_query_and_the_peak_is_the_largest(tmp_path):
    jobs = [_benchmark_file(tmp_path / "match.tsv", 1.5, 240.5), _benchmark_file(tmp_path / "r0-c0.tsv", 2.5, 610.25)]
    cost = adapter_cost(jobs, queries=8)
    # (1.5 + 2.5) s over 8 queries; the larger of the two peaks
    assert cost["seconds_per_query"] == pytest.approx(0.5)
    assert cost["peak_memory_mb"] == 610.25
    assert cost["jobs"] == 2 and cost["queries"] == 8 and cost["wall_s"] == pytest.approx(4.0)


def test_a_figure_a_job_lacks_is_not_measured(tmp_path):
    jobs = [_benchmark_file(tmp_path / "a.tsv", 1.0, 200.0), _benchmark_file(tmp_path / "b.tsv", 1.0, "NA")]
    cost = adapter_cost(jobs, queries=4)
    assert cost["peak_memory_mb"] is None
    assert cost["seconds_per_query"] == pytest.approx(0.5)
    assert adapter_cost([], queries=4)["seconds_per_query"] is None


@pytest.mark.parametrize("text, message", [
    ("", "no header and row"),
    ("s\tmax_rss\n", "no header and row"),
    ("wall\tmax_rss\n1\t2\n", "no column 's'"),
    (HEADER + "fast\t0:00:01\t2\t3\t4\t5\t6\t7\t8\t9\n", "holds 'fast', not a number"),
    (HEADER + "-1\t0:00:01\t2\t3\t4\t5\t6\t7\t8\t9\n", "not a non-negative number"),
])
def test_a_bad_benchmark_file_is_refused_naming_it(tmp_path, text, message):
    path = tmp_path / "job.tsv"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as raised:
        read_job_benchmark(path)
    assert str(path) in str(raised.value)


def test_descriptor_bytes_are_those_of_one_row_of_the_features_written(tmp_path):
    np.save(tmp_path / "hog.npy", np.zeros((5, 756), np.float32))
    np.save(tmp_path / "pixels.npy", np.zeros((3, 32, 64), np.uint8))
    np.save(tmp_path / "none.npy", np.zeros((0, 756), np.float32))
    assert descriptor_bytes(tmp_path / "hog.npy") == 756 * 4
    assert descriptor_bytes(tmp_path / "pixels.npy") == 32 * 64
    assert descriptor_bytes(tmp_path / "none.npy") is None  # a window the adapter could not describe
    (tmp_path / "broken.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(InputError, match="cannot be read as a features file") as raised:
        descriptor_bytes(tmp_path / "broken.npy")
    assert "broken.npy" in str(raised.value)


def test_encode_time_is_per_described_frame(tmp_path):
    jobs = [_benchmark_file(tmp_path / "db.tsv", 0.75, 300.0), _benchmark_file(tmp_path / "query.tsv", 1.25, 310.0)]
    # 10 database frames through 3 windows and 10 query frames through 7: 100 frames described in 2 s
    assert encode_cost(jobs, frames=10 * 3 + 10 * 7) == pytest.approx(0.02)
    assert encode_cost(jobs, frames=0) is None
    assert encode_cost([], frames=5) is None


def test_the_cpu_model_is_named():
    model = cpu_model()
    assert isinstance(model, str) and model.strip() and model != "unknown"


def test_the_frames_a_describe_job_described_are_counted_over_its_windows(tmp_path):
    from placebench.adapters.features import describe_frames
    from placebench.adapters.testing import synthetic_route
    from placebench.data.frametable import FrameTable, write_frame_table
    from placebench.reporting.costs import described_frames

    def table(path, images, index):
        n = len(images)
        write_frame_table(FrameTable(images, np.asarray(index), np.zeros(n), np.array(["x"] * n, dtype=object)), path)
        return path

    images = synthetic_route(10)
    traversal = table(tmp_path / "t.parquet", images, np.arange(10))
    db = table(tmp_path / "db.parquet", images[:6], np.arange(6))
    query = table(tmp_path / "q.parquet", images[4:], np.arange(4, 10))
    describe_frames("sad", traversal, out=tmp_path / "f", sides=[(db, ["full", "x0-38"]), (query, ["full", "x26-64"])])
    # full: the union of both sides (10 frames); x0-38: the database's 6; x26-64: the query's 6
    assert described_frames(tmp_path / "f") == 10 + 6 + 6


def test_the_fit_job_gives_fit_time_and_memory_and_an_adapter_without_one_is_not_measured(tmp_path):
    from placebench.reporting.costs import fit_cost

    job = _benchmark_file(tmp_path / "fit.tsv", 12.75, 1480.5)
    assert fit_cost(job) == {"fit_seconds": 12.75, "fit_peak_memory_mb": 1480.5, "fit_jobs": 1}
    assert fit_cost(None) == {"fit_seconds": None, "fit_peak_memory_mb": None, "fit_jobs": 0}
    (tmp_path / "bad.tsv").write_text(HEADER + "slow\t0:00:01\t2\t3\t4\t5\t6\t7\t8\t9\n")
    with pytest.raises(InputError, match="holds 'slow', not a number") as raised:
        fit_cost(tmp_path / "bad.tsv")
    assert "bad.tsv" in str(raised.value)


def test_the_cost_record_carries_the_fit_of_each_adapter_that_fits(tmp_path):
    import json

    import yaml
    from workflow_helpers import TINY_BENCHMARK

    from placebench.data.frametable import FrameTable, write_frame_table
    from placebench.protocols.benchmark import load_benchmark
    from placebench.reporting.costs import measure_costs

    definition = tmp_path / "tiny.yaml"
    definition.write_text(yaml.safe_dump({k: v for k, v in TINY_BENCHMARK.items() if k != "loop_closure"}))
    bench = load_benchmark(definition)
    n = 6
    query = tmp_path / "query.parquet"
    write_frame_table(FrameTable(np.zeros((n, 32, 64), np.uint8), np.arange(n), np.zeros(n),
                                 np.array(["x"] * n, dtype=object)), query)
    match = _benchmark_file(tmp_path / "match.tsv", 3.0, 200.0)
    fit = _benchmark_file(tmp_path / "fit.tsv", 40.5, 900.0)
    runs = {"learned": {"jobs": [match], "queries": [query], "describe": None, "fit": str(fit)},
            "seqslam": {"jobs": [match], "queries": [query], "describe": None, "fit": None}}
    measure_costs(bench, runs=json.loads(json.dumps(runs, default=str)), views=2, out=tmp_path / "costs.json")
    record = json.loads((tmp_path / "costs.json").read_text())
    assert record["adapters"]["learned"]["fit_seconds"] == 40.5
    assert record["adapters"]["learned"]["fit_peak_memory_mb"] == 900.0
    assert record["adapters"]["learned"]["seconds_per_query"] == pytest.approx(3.0 / (n * 2))
    assert record["adapters"]["seqslam"]["fit_seconds"] is None
    assert record["adapters"]["seqslam"]["fit_peak_memory_mb"] is None
    assert record["machine"]["cpu"] == cpu_model()
