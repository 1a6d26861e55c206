"""Cost records: Snakemake's benchmark files read, summed per adapter, descriptor sizes, bad files named."""

from __future__ import annotations

import numpy as np
import pytest

from placebench.costs import adapter_cost, cpu_model, descriptor_bytes, read_job_benchmark
from placebench.errors import InputError
from placebench.registry import make_adapter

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


def test_descriptor_bytes_where_the_adapter_computes_descriptors():
    images = np.zeros((3, 32, 64), dtype=np.uint8)
    # HOG on 64x32: 16x16 blocks moved by 8 pixels, 7 x 3 blocks of 2 x 2 cells of 9 bins, float32
    assert descriptor_bytes(make_adapter("hog"), images) == 7 * 3 * 4 * 9 * 4
    assert descriptor_bytes(make_adapter("seq(hog)"), images) == 7 * 3 * 4 * 9 * 4
    # SAD and SeqSLAM compare images directly: no descriptor of theirs has a size to measure
    assert descriptor_bytes(make_adapter("sad"), images) is None
    assert descriptor_bytes(make_adapter("seqslam"), images) is None


def test_the_cpu_model_is_named():
    model = cpu_model()
    assert isinstance(model, str) and model.strip() and model != "unknown"
