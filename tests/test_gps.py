"""GPS reader: the four real Nordland logs, hand-written logs with each defect, interpolation."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import numpy as np
import pyproj
import pytest

from placebench.errors import InputError
from placebench.data.gps import (
    GpsLogWarning,
    WARNING_KINDS,
    interpolate_positions,
    local_xy,
    log_origin,
    parse_tid,
    read_gps_log,
)

HEADER = "tid,lat,lon,speed,course,alt"


def write_log(path: Path, rows: list[str], newline: str = "\r") -> Path:
    path.write_bytes(newline.join([HEADER, *rows]).encode())
    return path


def read_quietly(path: Path, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GpsLogWarning)
        return read_gps_log(path, **options)


def nonzero(counts: dict[str, int]) -> dict[str, int]:
    return {kind: n for kind, n in counts.items() if n}


# --- the real logs ----------------------------------------------------------------------------

REAL = {
    # season: (data rows, kept rows, non-zero counts, longest gap in s)
    "spring": (32695, 32371, {"repeated_time": 324, "gap": 1804, "position_jump": 1}, 156.0),
    "summer": (
        33974,
        33938,
        {"malformed_row": 1, "backwards_time": 1, "repeated_time": 34, "gap": 447, "position_jump": 2},
        2348.0,
    ),
    "fall": (32376, 32375, {"decimal_row": 1, "gap": 1275, "position_jump": 2}, 161.0),
    "winter": (33506, 33462, {"repeated_time": 44, "gap": 401}, 158.0),
}


@pytest.mark.shared
@pytest.mark.parametrize("season", sorted(REAL))
def test_real_log_loads_with_counted_warnings(shared_dir: Path, season: str) -> None:
    path = shared_dir / "data" / "nordland-gps" / f"{season}.csv"
    with pytest.warns(GpsLogWarning) as caught:
        log = read_gps_log(path)
    n_rows, kept, counts, longest_gap = REAL[season]
    assert log.n_rows == n_rows
    assert len(log) == kept
    assert nonzero(log.counts) == counts
    assert log.max_gap_s == longest_gap
    # dropped rows plus kept rows account for every data row
    dropped = sum(log.counts[k] for k in ("malformed_row", "decimal_row", "backwards_time", "repeated_time"))
    assert kept + dropped == n_rows
    # one warning per defect kind, naming the file
    assert len(caught) == len(counts)
    assert all(str(w.message).startswith(str(path)) for w in caught)
    assert np.all(np.diff(log.time_s) > 0)
    # Trondheim (63.4 N, 10.4 E) to Bodo (67.3 N, 14.4 E) area, nothing invented
    assert 63.4 < log.lat_deg.min() and log.lat_deg.max() < 67.4
    assert 10.4 < log.lon_deg.min() and log.lon_deg.max() < 15.5


@pytest.mark.shared
def test_real_log_defects_are_the_documented_rows(shared_dir: Path) -> None:
    folder = shared_dir / "data" / "nordland-gps"
    summer = read_quietly(folder / "summer.csv")
    # line 7192 is "322.28,-0.36,1.41,0,,", its neighbours are kept
    assert 7192 not in summer.line and {7191, 7193} <= set(summer.line)
    assert summer.time_s[0] == 5 * 3600 + 38 * 60
    fall = read_quietly(folder / "fall.csv")
    # the decimal row "4401,1340,0,0.62,-3.65,0" (line 7124) would have been a 27,669 s jump back
    assert 7124 not in fall.line and {7123, 7125} <= set(fall.line)
    assert fall.max_gap_s < 200


@pytest.mark.shared
def test_real_logs_share_the_route_and_gaps_give_no_position(shared_dir: Path) -> None:
    folder = shared_dir / "data" / "nordland-gps"
    logs = {s: read_quietly(folder / f"{s}.csv") for s in REAL}
    origin = log_origin(logs["summer"])
    for season, log in logs.items():
        x, y = local_xy(log.lat_deg[[0, -1]], log.lon_deg[[0, -1]], origin_deg=origin)
        # every season starts in Trondheim (within 100 m of summer's first fix) ...
        assert np.hypot(x[0], y[0]) < 100, season
        # ... and ends in Bodo, about 470 km away as the crow flies
        assert 450_000 < np.hypot(x[1], y[1]) < 490_000, season
    summer = logs["summer"]
    start = np.flatnonzero(np.diff(summer.time_s) == 2348.0)[0]
    inside_gap = summer.time_s[start] + np.array([1.0, 1000.0, 2347.0])
    positions = interpolate_positions(summer, inside_gap, max_gap_s=3.0)
    assert not positions.valid.any()
    assert positions.counts["in_gap"] == 3


# --- hand-written logs ------------------------------------------------------------------------


@pytest.mark.parametrize("newline", ["\r", "\n", "\r\n"])
def test_line_endings_and_format(tmp_path: Path, newline: str) -> None:
    path = write_log(tmp_path / "log.csv", ["5380000,6343678,1040109,0,17807,1270", "5380150,6343680,1040100,0,0,0"], newline)
    log = read_gps_log(path)
    np.testing.assert_array_equal(log.time_s, [5 * 3600 + 38 * 60, 5 * 3600 + 38 * 60 + 1.5])
    np.testing.assert_allclose(log.lat_deg, [63.43678, 63.43680])
    np.testing.assert_allclose(log.lon_deg, [10.40109, 10.40100])
    np.testing.assert_array_equal(log.line, [2, 3])
    assert nonzero(log.counts) == {}


def test_parse_tid() -> None:
    assert parse_tid(5380000) == 5 * 3600 + 38 * 60
    assert parse_tid(23595999) == 86399.99
    assert parse_tid(1234) == 12.34
    assert parse_tid(5386000) is None  # 60 seconds
    assert parse_tid(5600000) is None  # 60 minutes
    assert parse_tid(24000000) is None
    assert parse_tid(-100) is None


ROWS_WITH_EACH_DEFECT = [
    "1000000,6000000,1000000,0,0,0",  # 01:00:00 kept
    "1000100,6000010,1000000,0,0,0",  # kept
    "322.28,-0.36,1.41,0,,",  # malformed: empty fields
    "1000200,6000020,1000000,0,0",  # malformed: five fields
    "1000200,abc,1000000,0,0,0",  # malformed: not a number
    "4401,1340,0,0.62,-3.65,0",  # decimals
    "1006000,6000030,1000000,0,0,0",  # invalid time: 60 s
    "1000300,9100000,1000000,0,0,0",  # latitude 91
    "1000300,6000030,18100000,0,0,0",  # longitude 181
    "1000300,0,0,0,0,0",  # no fix
    "1000200,6000020,1000000,0,0,0",  # kept
    "1000100,6000099,1000000,0,0,0",  # backwards: dropped
    "1000200,6000098,1000000,0,0,0",  # repeated: dropped
    "1000400,6000040,1000000,0,0,0",  # kept (2 s after the last kept row: a gap over 1.5 s)
    "1000500,6005040,1000000,0,0,0",  # kept, but 5 km in 1 s: a jump
    "",  # blank line: ignored
]


def test_each_defect_is_counted_and_dropped_or_kept(tmp_path: Path, caplog) -> None:
    path = write_log(tmp_path / "defects.csv", ROWS_WITH_EACH_DEFECT)
    with caplog.at_level(logging.WARNING, logger="placebench.data.gps"), pytest.warns(GpsLogWarning) as caught:
        log = read_gps_log(path)
    expected = {
        "malformed_row": 3,
        "decimal_row": 1,
        "invalid_time": 1,
        "position_out_of_range": 2,
        "no_fix": 1,
        "backwards_time": 1,
        "repeated_time": 1,
        "gap": 1,
        "position_jump": 1,
    }
    assert nonzero(log.counts) == expected
    assert set(log.counts) == set(WARNING_KINDS)
    assert log.n_rows == len(ROWS_WITH_EACH_DEFECT) - 1
    np.testing.assert_array_equal(log.time_s, 3600 + np.array([0, 1, 2, 4, 5]))
    np.testing.assert_allclose(log.lat_deg, [60.0, 60.0001, 60.0002, 60.0004, 60.0504])
    np.testing.assert_array_equal(log.line, [2, 3, 12, 15, 16])
    assert log.max_gap_s == 2.0
    assert len(caught) == len(expected)
    assert len([r for r in caplog.records if r.name == "placebench.data.gps"]) == len(expected)
    assert any("1 rows whose time runs backwards dropped" in str(w.message) for w in caught)


def test_midnight_rollover_adds_a_day(tmp_path: Path) -> None:
    path = write_log(
        tmp_path / "night.csv",
        ["23595800,6000000,1000000,0,0,0", "23595900,6000001,1000000,0,0,0", "0,6000002,1000000,0,0,0", "100,6000003,1000000,0,0,0"],
    )
    log = read_quietly(path)
    np.testing.assert_array_equal(log.time_s, [86398, 86399, 86400, 86401])
    assert nonzero(log.counts) == {"midnight_rollover": 1}


def test_a_step_back_across_midnight_is_backwards(tmp_path: Path) -> None:
    path = write_log(
        tmp_path / "night.csv",
        ["23595900,6000000,1000000,0,0,0", "1000,6000001,1000000,0,0,0", "23595950,6000002,1000000,0,0,0", "1100,6000003,1000000,0,0,0"],
    )
    log = read_quietly(path)  # 23:59:59, 00:00:10, 23:59:59.50 (back), 00:00:11
    np.testing.assert_array_equal(log.time_s, [86399, 86410, 86411])
    assert nonzero(log.counts) == {"midnight_rollover": 1, "backwards_time": 1, "gap": 1}


def test_a_short_step_back_is_not_a_rollover(tmp_path: Path) -> None:
    path = write_log(tmp_path / "back.csv", ["12000000,6000000,1000000,0,0,0", "2000000,6000001,1000000,0,0,0"])
    log = read_quietly(path)  # 12:00 then 02:00: ten hours back, a wrong clock, not midnight
    assert nonzero(log.counts) == {"backwards_time": 1}
    assert len(log) == 1


# --- interpolation ----------------------------------------------------------------------------


@pytest.fixture
def gapped_log(tmp_path: Path):
    # fixes at 0, 1, 2 s and 10 s (an 8 s gap), moving north 1e-5 degree per row
    rows = [f"{tid},{6000000 + i},1000000,0,0,0" for i, tid in enumerate([0, 100, 200, 1000])]
    return read_quietly(write_log(tmp_path / "gapped.csv", rows))


def test_interpolation_respects_the_gap_limit(gapped_log) -> None:
    times = np.array([-1.0, 0.0, 0.5, 2.0, 5.0, 10.0, 11.0, np.nan])
    positions = interpolate_positions(gapped_log, times, max_gap_s=3.0)
    expected_lat = [np.nan, 60.0, 60.000005, 60.00002, np.nan, 60.00003, np.nan, np.nan]
    np.testing.assert_allclose(positions.lat_deg, expected_lat, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(positions.valid, np.isfinite(expected_lat))
    assert positions.counts == {"requested": 8, "positioned": 4, "outside_log": 3, "in_gap": 1}
    np.testing.assert_array_equal(np.isfinite(positions.x_m), positions.valid)

    wider = interpolate_positions(gapped_log, times, max_gap_s=8.0)
    assert wider.lat_deg[4] == pytest.approx(60.00002 + 0.00001 * 3 / 8, abs=1e-12)
    assert wider.counts["in_gap"] == 0


def test_metric_positions_agree_with_geodesic_distance(gapped_log) -> None:
    positions = interpolate_positions(gapped_log, np.array([0.0, 1.0, 10.0]), origin_deg=(60.0, 10.0))
    np.testing.assert_allclose(positions.x_m, 0.0, atol=1e-6)  # due north of the origin
    assert np.all(np.diff(positions.y_m) > 0)
    _, _, metres = pyproj.Geod(ellps="WGS84").inv([10.0] * 3, [60.0] * 3, positions.lon_deg, positions.lat_deg)
    np.testing.assert_allclose(positions.y_m, metres, rtol=1e-9, atol=1e-6)
    # one hundred-thousandth of a degree of latitude at 60 N is about 1.1 m
    assert positions.y_m[1] == pytest.approx(1.116, abs=0.01)

    # 470 km from the origin (Trondheim to Bodo), short distances stay within 0.1 % of geodesic
    geod = pyproj.Geod(ellps="WGS84")
    for dlat, dlon in ((0.0, 0.0002), (0.0001, 0.0), (0.0001, 0.0001)):
        x, y = local_xy(np.array([67.28, 67.28 + dlat]), np.array([14.40, 14.40 + dlon]), origin_deg=(63.43678, 10.40109))
        _, _, true_m = geod.inv(14.40, 67.28, 14.40 + dlon, 67.28 + dlat)
        assert np.hypot(x[1] - x[0], y[1] - y[0]) == pytest.approx(true_m, rel=1e-3)

    x, y = local_xy(np.array([60.0, 60.0]), np.array([10.0, 10.001]), origin_deg=(60.0, 10.0))
    assert x[1] > 0 and x[1] == pytest.approx(55.8, abs=0.1)  # east, 0.001 deg of longitude at 60 N
    assert positions.origin_deg == (60.0, 10.0)


def test_default_origin_is_the_first_fix(gapped_log) -> None:
    positions = interpolate_positions(gapped_log, np.array([0.0]))
    assert positions.origin_deg == log_origin(gapped_log) == (60.0, 10.0)
    assert positions.xy.shape == (1, 2)
    np.testing.assert_allclose(positions.xy, 0.0, atol=1e-9)


def test_interpolation_rejects_bad_options(gapped_log) -> None:
    with pytest.raises(ValueError, match="max_gap_s"):
        interpolate_positions(gapped_log, np.array([0.0]), max_gap_s=0)
    with pytest.raises(ValueError, match="one-dimensional"):
        interpolate_positions(gapped_log, np.zeros((2, 2)))


# --- bad input --------------------------------------------------------------------------------


def assert_input_error(path: Path, problem: str) -> None:
    with pytest.raises(InputError, match=problem) as info:
        read_quietly(path)
    assert info.value.path == str(path)


def test_missing_log(tmp_path: Path) -> None:
    assert_input_error(tmp_path / "absent.csv", "no such GPS log")


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    path.write_bytes(b"")
    assert_input_error(path, "header is 'an empty file'")


def test_wrong_header(tmp_path: Path) -> None:
    path = tmp_path / "other.csv"
    path.write_text("time,latitude,longitude\n1,2,3\n")
    assert_input_error(path, "expected 'tid,lat,lon,speed,course,alt'")


def test_header_only(tmp_path: Path) -> None:
    assert_input_error(write_log(tmp_path / "header.csv", []), "no valid rows")


def test_no_valid_rows(tmp_path: Path) -> None:
    path = write_log(tmp_path / "bad.csv", ["322.28,-0.36,1.41,0,,", "1.5,2,3,4,5,6"])
    assert_input_error(path, r"no valid rows \(1 malformed_row, 1 decimal_row\)")
