"""The embedded dataset's generator: determinism, real video files, NRK-format GPS logs,
speed profiles with a stop, and a benchmark that is solvable but not trivial."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import subprocess
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np
import pytest

from placebench.data.frametable import sha256_file
from placebench.embedded import synth

SHORT_S = 2.0  # seconds of video per condition in the generated test datasets


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("embedded")
    synth.generate_embedded_dataset(out, seed=synth.DEFAULT_SEED, duration_s=SHORT_S)
    return out


@pytest.fixture(scope="module")
def traversals() -> dict[str, synth.Traversal]:
    return {condition: synth.render_traversal(condition) for condition in synth.CONDITIONS}


def _ffmpeg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", *args], capture_output=True)


def _decode_rgb(path: Path) -> np.ndarray:
    run = _ffmpeg("-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "rgb24", "-")
    assert run.returncode == 0, run.stderr.decode()
    return np.frombuffer(run.stdout, np.uint8).reshape(-1, synth.HEIGHT, synth.WIDTH, 3)


def _read_log(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    return lines, np.array([[int(field) for field in line.split(",")] for line in lines[1:]], dtype=np.int64)


def _clock_seconds(tid: np.ndarray) -> np.ndarray:
    return (tid // 1000000) * 3600 + (tid // 10000 % 100) * 60 + (tid // 100 % 100) + (tid % 100) / 100.0


def _metres_between(lat_a, lon_a, lat_b, lon_b) -> np.ndarray:
    """Distance in metres on a sphere (haversine), for checking GPS noise."""
    lat_a, lon_a, lat_b, lon_b = map(np.radians, (lat_a, lon_a, lat_b, lon_b))
    h = np.sin((lat_b - lat_a) / 2) ** 2 + np.cos(lat_a) * np.cos(lat_b) * np.sin((lon_b - lon_a) / 2) ** 2
    return 2 * 6371008.8 * np.arcsin(np.sqrt(h))


# --- determinism ----------------------------------------------------------------------------


def test_two_generations_are_byte_identical(dataset: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    synth.generate_embedded_dataset(again, seed=synth.DEFAULT_SEED, duration_s=SHORT_S)
    names = sorted(p.name for p in dataset.iterdir())
    assert names == sorted(p.name for p in again.iterdir())
    assert names == sorted(["dataset.json"] + [f"{c}.mp4" for c in synth.CONDITIONS]
                           + [f"{c}.gps.csv" for c in synth.CONDITIONS])
    for name in names:
        assert (dataset / name).read_bytes() == (again / name).read_bytes(), name


def test_conditions_rendered_side_by_side_give_the_same_files(dataset: Path, tmp_path: Path) -> None:
    parallel = tmp_path / "parallel"
    synth.generate_embedded_dataset(parallel, seed=synth.DEFAULT_SEED, duration_s=SHORT_S, workers=2)
    names = sorted(p.name for p in dataset.iterdir())
    assert names == sorted(p.name for p in parallel.iterdir())
    for name in names:
        assert (dataset / name).read_bytes() == (parallel / name).read_bytes(), name


def test_the_seed_changes_the_data(dataset: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    synth.generate_embedded_dataset(other, seed=7, duration_s=SHORT_S)
    for name in ("summer.mp4", "winter.gps.csv"):
        assert (dataset / name).read_bytes() != (other / name).read_bytes(), name


def test_a_shortened_traversal_is_a_prefix_of_the_full_one(traversals) -> None:
    short = synth.render_traversal("winter", duration_s=3.3)
    full = traversals["winter"]
    assert len(short) == 82  # floor(3.3 * 25)
    np.testing.assert_array_equal(short.s_m, full.s_m[:82])
    np.testing.assert_array_equal(short.frame(81), full.frame(81))


# --- the files ------------------------------------------------------------------------------


@pytest.mark.parametrize("condition", synth.CONDITIONS)
def test_video_is_h264_at_25_fps_with_one_frame_per_25th_second(dataset: Path, condition: str) -> None:
    video = dataset / f"{condition}.mp4"
    info = _ffmpeg("-i", str(video)).stderr.decode()
    stream = next(line for line in info.splitlines() if "Video:" in line)
    assert "h264" in stream and f"{synth.WIDTH}x{synth.HEIGHT}" in stream and "25 fps" in stream, stream

    packets = _ffmpeg("-v", "error", "-i", str(video), "-map", "0:v:0", "-c", "copy", "-f", "framecrc", "-")
    text = packets.stdout.decode()
    timebase = re.search(r"#tb 0: (\d+)/(\d+)", text)
    pts = np.sort([int(line.split(",")[2]) for line in text.splitlines() if line and not line.startswith("#")])
    seconds = pts * int(timebase.group(1)) / int(timebase.group(2))
    assert len(pts) == round(SHORT_S * synth.FPS)
    assert seconds[0] == 0.0
    np.testing.assert_allclose(np.diff(seconds), 1.0 / synth.FPS)


@pytest.mark.parametrize("condition", synth.CONDITIONS)
def test_video_holds_the_rendered_frames_in_order(dataset: Path, condition: str) -> None:
    decoded = _decode_rgb(dataset / f"{condition}.mp4")
    traversal = synth.render_traversal(condition, duration_s=SHORT_S)
    assert decoded.shape == (len(traversal), synth.HEIGHT, synth.WIDTH, 3)
    for index in (0, len(traversal) // 2, len(traversal) - 1):
        rendered = traversal.frame(index).astype(np.float64)
        error = np.abs(decoded[index] - rendered).mean()
        elsewhere = np.abs(decoded[(index + len(traversal) // 2) % len(traversal)] - rendered).mean()
        assert error < 9.0  # lossy H.264 at CRF 28 plus 4:2:0 chroma
        assert error < 0.6 * elsewhere


def test_card_describes_the_files(dataset: Path) -> None:
    card = json.loads((dataset / "dataset.json").read_text())
    assert card["conditions"] == list(synth.CONDITIONS)
    assert (card["fps"], card["width"], card["height"], card["seed"]) == (25, 320, 180, synth.DEFAULT_SEED)
    assert 5.0 <= card["ground_truth_radius_m"] <= 50.0
    for condition, entry in card["traversals"].items():
        assert entry["frames"] == round(entry["duration_s"] * synth.FPS) == round(SHORT_S * synth.FPS)
        hours, minutes, seconds = entry["t0_clock"].split(":")
        assert int(hours) * 3600 + int(minutes) * 60 + float(seconds) == pytest.approx(entry["t0_clock_s"])
        for name in (entry["video"], entry["gps"]):
            assert card["sha256"][name] == sha256_file(dataset / name)
    clocks = [entry["t0_clock_s"] for entry in card["traversals"].values()]
    assert len(set(clocks)) == len(clocks)


def test_a_failure_while_encoding_leaves_no_file(tmp_path: Path) -> None:
    broken = dataclasses.replace(synth.render_traversal("summer", duration_s=1.0), condition="monsoon")
    with pytest.raises(ValueError, match="monsoon"):
        synth.write_video(broken, tmp_path / "summer.mp4")
    assert list(tmp_path.iterdir()) == []


def test_unknown_condition_and_empty_duration_are_refused() -> None:
    with pytest.raises(ValueError, match="autumn"):
        synth.render_traversal("autumn")
    with pytest.raises(ValueError, match="no frame"):
        synth.render_traversal("summer", duration_s=0.01)


# --- GPS log --------------------------------------------------------------------------------


def test_written_gps_log_is_the_nrk_format(dataset: Path, traversals) -> None:
    lines, rows = _read_log(dataset / "summer.gps.csv")
    assert lines[0] == "tid,lat,lon,speed,course,alt"
    assert all(re.fullmatch(r"\d+(,\d+){5}", line) for line in lines[1:])
    expected = synth.gps_csv_text(synth.gps_log(synth.render_traversal("summer", duration_s=SHORT_S)))
    assert (dataset / "summer.gps.csv").read_text() == expected


@pytest.mark.parametrize("condition", synth.CONDITIONS)
def test_gps_log_rate_units_noise_and_dropouts(condition: str, traversals, tmp_path: Path) -> None:
    traversal = traversals[condition]
    path = tmp_path / "log.csv"
    path.write_text(synth.gps_csv_text(synth.gps_log(traversal)))
    _, rows = _read_log(path)
    tid, lat, lon, speed, course, alt = rows.T
    assert np.all((tid % 100 < 100) & (tid // 100 % 100 < 60) & (tid // 10000 % 100 < 60) & (tid < 24000000))
    clock = _clock_seconds(tid)
    steps = np.diff(clock)
    assert np.all(steps >= 1.0)
    assert np.median(steps) == 1.0 and np.mean(steps == 1.0) > 0.9  # about 1 Hz
    assert np.sum(steps == 2.0) >= 1  # single missing seconds
    assert np.any((steps >= 5.0) & (steps <= 20.0))  # the tunnel's gap
    assert steps.max() <= 20.0
    assert clock[0] <= traversal.t0_clock_s + 1.0 and clock[-1] >= traversal.t0_clock_s + traversal.duration_s - 1.0

    # Placed in Norway (degrees are integers in 1e-5 degree).
    assert np.all((lat > 5800000) & (lat < 7120000) & (lon > 450000) & (lon < 3120000))
    # Fixes are noisy true positions at (clock - t0) seconds of video time: a few metres off.
    video_t = clock - traversal.t0_clock_s
    true_lat, true_lon = synth._to_lat_lon(*traversal.world.route.point(traversal.profile.position(video_t)))
    error = _metres_between(lat / 1e5, lon / 1e5, true_lat, true_lon)
    assert 1.0 < np.sqrt(np.mean(error ** 2)) < 6.0
    assert np.max(error) < 15.0
    # Speed in 0.01 knot, course in 0.01 degree from north, altitude in cm.
    true_speed = traversal.profile.speed(video_t)
    moving = true_speed > 1.0
    np.testing.assert_allclose(speed[moving] / 100 * 1852 / 3600, true_speed[moving], atol=0.5)
    assert np.all(speed[~moving & (true_speed == 0)] == 0)
    assert np.all((course >= 0) & (course < 36000))
    assert np.all((alt > 0) & (alt < 20000))


def test_gps_course_follows_the_track(traversals) -> None:
    log = synth.gps_log(traversals["winter"])
    lat, lon, course = log["lat"].to_numpy() / 1e5, log["lon"].to_numpy() / 1e5, log["course"].to_numpy() / 100
    north = np.diff(lat) * 111_200.0
    east = np.diff(lon) * 111_200.0 * math.cos(math.radians(lat[0]))
    moving = np.hypot(north, east) > 15.0
    bearing = np.degrees(np.arctan2(east, north)) % 360.0
    difference = (bearing[moving] - course[1:][moving] + 180.0) % 360.0 - 180.0
    assert np.median(np.abs(difference)) < 10.0


# --- speed profile: a stop, and frame index is not place ------------------------------------


@pytest.mark.parametrize("condition", synth.CONDITIONS)
def test_each_traversal_stops_for_several_seconds(condition: str, traversals) -> None:
    traversal = traversals[condition]
    still = np.flatnonzero(traversal.speed_mps == 0.0)
    assert len(still) >= 5 * synth.FPS
    assert np.all(np.diff(still) == 1)  # one stop
    assert np.ptp(traversal.s_m[still]) == 0.0
    moving = traversal.speed_mps > 1.0
    assert traversal.speed_mps[moving].std() > 1.5  # speed is far from constant
    assert 150.0 <= traversal.duration_s <= 240.0
    # Every traversal covers the whole route: the last frame is within 0.1 s of its end.
    assert traversal.s_m[0] == 0.0
    assert traversal.s_m[-1] == pytest.approx(synth.ROUTE_LENGTH_M, abs=0.1 * traversal.speed_mps[-1])
    # Two frames inside the stop show the same place: only sensor noise differs.
    a, b = traversal.frame(int(still[5])), traversal.frame(int(still[-5]))
    c = traversal.frame(min(int(still[-1]) + 10 * synth.FPS, len(traversal) - 1))
    assert np.abs(a.astype(int) - b).mean() < 0.3 * np.abs(a.astype(int) - c).mean()


def test_frame_index_is_not_place(traversals) -> None:
    summer, winter, dusk = (traversals[c] for c in synth.CONDITIONS)
    radius = synth.recommended_radius_m([summer, winter, dusk])
    n = min(len(summer), len(winter), len(dusk))
    for a, b in ((summer, winter), (summer, dusk), (winter, dusk)):
        apart = np.abs(a.s_m[:n] - b.s_m[:n])
        # Most frames with the same index show places farther apart than the ground-truth radius.
        assert np.mean(apart > radius) > 0.6, (a.condition, b.condition)
        assert apart.max() > 150.0
    durations = {t.duration_s for t in traversals.values()}
    stops = {t.stops[0][2] for t in traversals.values()}
    assert len(durations) == 3 and len(stops) == 3


# --- appearance: strong change, same world ---------------------------------------------------


def _grey(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float64)


def test_conditions_change_appearance_strongly() -> None:
    places = np.arange(100.0, synth.ROUTE_LENGTH_M, 300.0)
    views = {c: np.stack([_grey(synth.render_view(c, s)) for s in places]) for c in synth.CONDITIONS}
    ground = slice(int(0.75 * synth.HEIGHT), synth.HEIGHT)
    summer, winter, dusk = views["summer"], views["winter"], views["dusk"]
    assert winter.mean() > summer.mean() + 25.0  # snow brightens
    assert dusk.mean() < summer.mean() - 30.0  # dusk darkens
    # Snow hides the ground's texture: lower local contrast in winter.
    texture = {c: np.abs(np.diff(v[:, ground], axis=2)).mean() for c, v in views.items()}
    assert texture["winter"] < 0.6 * texture["summer"]
    # Sensor noise at dusk: two renderings of one place with different noise frames differ.
    pose = synth._pose(synth.make_world(), synth._mount(2, synth.DEFAULT_SEED), 500.0, 0.0, 0.0)
    look = synth._look("dusk", synth.DEFAULT_SEED)
    first = synth._render(synth.make_world(), look, pose, noise_index=0, seed=synth.DEFAULT_SEED)
    second = synth._render(synth.make_world(), look, pose, noise_index=1, seed=synth.DEFAULT_SEED)
    assert 4.0 < np.abs(first.astype(int) - second).mean() < 15.0


# --- solvable but not trivial ---------------------------------------------------------------


def _thumbnail(image: np.ndarray) -> np.ndarray:
    """64x32 grey thumbnail, normalised to zero mean and unit variance."""
    small = cv2.resize(_grey(image), (64, 32), interpolation=cv2.INTER_AREA)
    return ((small - small.mean()) / max(small.std(), 1e-6)).ravel()


def test_same_place_is_closer_across_conditions_but_nearest_neighbour_is_imperfect() -> None:
    places = np.arange(10.0, synth.ROUTE_LENGTH_M - 10.0, 20.0)
    summer = np.stack([_thumbnail(synth.render_view("summer", s)) for s in places])
    winter = np.stack([_thumbnail(synth.render_view("winter", s)) for s in places])
    sad = np.abs(summer[:, None, :] - winter[None, :, :]).mean(axis=2)  # (database, query)
    same = np.diag(sad)
    other = ~np.eye(len(places), dtype=bool)
    # The same place is much closer than other places...
    assert same.mean() < 0.85 * sad[other].mean()
    closer = (sad > same[None, :]) & other  # per query: places farther than the true one
    assert closer.sum(axis=0).mean() / (len(places) - 1) > 0.8
    # ...but a single image often matches a wrong place: not every query's nearest is right.
    nearest = sad.argmin(axis=0)
    correct = np.abs(nearest - np.arange(len(places))) <= 1
    assert 0.15 < correct.mean() < 0.8


def test_the_training_traversal_is_another_world_with_its_own_card(dataset: Path, tmp_path: Path) -> None:
    card = synth.generate_embedded_dataset(tmp_path, seed=synth.DEFAULT_SEED, duration_s=SHORT_S, training=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["training.gps.csv", "training.json", "training.mp4"]
    assert card == json.loads((tmp_path / "training.json").read_text())
    assert card["training"] == {"condition": "summer", "world_seed": synth.DEFAULT_SEED + 1}
    assert card["route"]["length_m"] == synth.TRAINING_ROUTE_M
    entry = card["traversals"]["training"]
    assert entry["frames"] == round(SHORT_S * synth.FPS)
    assert card["sha256"]["training.mp4"] == sha256_file(tmp_path / "training.mp4")
    # other places: the world of seed + 1 is not the world of the seed (its terrain differs)
    here = synth.make_world(synth.DEFAULT_SEED, synth.TRAINING_ROUTE_M)
    elsewhere = synth.make_world(synth.DEFAULT_SEED + 1, synth.TRAINING_ROUTE_M)
    assert not np.array_equal(here.route.heading, elsewhere.route.heading)
    assert not np.array_equal(here.zones, elsewhere.zones)
    # and the dataset's own card neither lists nor checksums it
    dataset_card = json.loads((dataset / "dataset.json").read_text())
    assert "training" not in dataset_card["traversals"] and "training.mp4" not in dataset_card["sha256"]
