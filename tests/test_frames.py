"""Frame extraction: the paper's selection and PNG-equivalent pixels, on a real clip and synthetic videos."""

from __future__ import annotations

import math
import subprocess
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np
import pytest

from placebench.errors import InputError
from placebench.data.frames import (
    GREY_FILTER,
    extract_frames,
    extract_frames_to_table,
    ffmpeg_exe,
    probe_video,
    selection_options,
)
from placebench.data.frametable import read_frame_table, sha256_file

GOPRO_FRAME_S = Fraction(1001, 30000)  # 29.97 fps


def ffmpeg(*args: str) -> None:
    subprocess.run([ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-y", *args], check=True)


def vfr_selection(n_frames: int, frame_s: Fraction, fps: Fraction) -> list[int]:
    """Indices of the source frames FFmpeg's vfr mode keeps at ``fps``, written out from the rule
    stated in placebench.data.frames (exact arithmetic, ties kept)."""
    kept, next_tick = [], 0
    duration = frame_s * fps
    for n in range(n_frames):
        t = n * frame_s * fps
        delta = t + duration - next_tick
        if delta < Fraction(-3, 5):
            continue
        tick = round(t) if delta > Fraction(3, 5) else next_tick
        kept.append(n)
        next_tick = tick + 1
    return kept


def png_frames(video: Path, out_dir: Path, selection: list[str]) -> np.ndarray:
    """The paper's route: FFmpeg writes PNGs, OpenCV reads them; returns (N, 32, 64) grey."""
    out_dir.mkdir()
    ffmpeg("-i", str(video), *selection, "-s", "64x32", "-vf", GREY_FILTER, str(out_dir / "images-%05d.png"))
    images = [cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in sorted(out_dir.glob("*.png"))]
    stacked = np.stack(images)
    assert stacked.shape[1:] == (32, 64, 3) and stacked.dtype == np.uint8
    assert (stacked[..., 0] == stacked[..., 1]).all() and (stacked[..., 0] == stacked[..., 2]).all()
    return stacked[..., 0]


# --- the real GoPro clip (29.97 fps, audio and data streams) -----------------------------------


@pytest.fixture(scope="module")
def clip(shared_dir: Path) -> Path:
    return shared_dir / "data" / "video" / "max-heromode.mp4"


@pytest.mark.shared
@pytest.mark.parametrize(
    ("fps", "png_selection"),
    [
        (1.0, ["-fps_mode", "vfr", "-enc_time_base", "1"]),
        (None, ["-fps_mode", "passthrough"]),
        (12.0, ["-fps_mode", "vfr", "-enc_time_base", "1:12"]),
    ],
)
def test_real_clip_matches_ffmpeg_png_output(clip: Path, tmp_path: Path, fps, png_selection) -> None:
    table = extract_frames(clip, fps=fps)
    expected = png_frames(clip, tmp_path / "png", png_selection)
    assert table.images.shape == expected.shape
    np.testing.assert_array_equal(table.images, expected)


@pytest.mark.shared
def test_real_clip_frame_selection_and_timestamps(clip: Path) -> None:
    one_fps = extract_frames(clip, fps=1.0)
    kept = vfr_selection(315, GOPRO_FRAME_S, Fraction(1))
    assert kept[:4] == [0, 11, 41, 71]
    assert len(one_fps) == len(kept) == 12
    np.testing.assert_allclose(one_fps.timestamp_s, [float(n * GOPRO_FRAME_S) for n in kept], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(one_fps.frame_index, np.arange(12))

    native = extract_frames(clip, fps=None)
    assert len(native) == 315
    np.testing.assert_allclose(native.timestamp_s, np.arange(315) * float(GOPRO_FRAME_S), rtol=0, atol=1e-9)
    # the 1 fps frames are exactly the kept native frames
    np.testing.assert_array_equal(one_fps.images, native.images[kept])

    twelve = extract_frames(clip, fps=12.0)
    assert len(twelve) == len(vfr_selection(315, GOPRO_FRAME_S, Fraction(12)))


@pytest.mark.shared
def test_real_clip_recipe_and_stream_facts(clip: Path) -> None:
    info = probe_video(clip)
    assert (info.width, info.height, info.fps) == (848, 480, 29.97)
    assert info.duration_s == pytest.approx(10.54)
    table = extract_frames(clip, fps=1.0, size=None)
    assert table.images.shape == (12, 480, 848)
    digest = sha256_file(clip)
    assert set(table.source_sha256) == {digest}
    recipe = table.recipe
    assert recipe["source_sha256"] == digest
    assert recipe["ffmpeg_version"].startswith("ffmpeg version")
    assert recipe["ffmpeg_output_options"]["fps_mode"] == "vfr"
    assert recipe["ffmpeg_output_options"]["enc_time_base"] == "1:1"
    assert recipe["filter"] == "lutyuv=u=128:v=128"


# --- synthetic videos with computable frames --------------------------------------------------


@pytest.fixture(scope="module")
def ramp_video(tmp_path_factory) -> Path:
    """4 s at 24 fps, lossless H.264, frame n has luma 16 + 2 n everywhere: a frame names itself."""
    path = tmp_path_factory.mktemp("ramp") / "ramp.mp4"
    ffmpeg(
        "-f", "lavfi", "-i", "color=c=black:s=96x48:r=24:d=4,format=yuv420p,geq=lum='16+2*N':cb=128:cr=128",
        "-c:v", "libx264", "-qp", "0", "-pix_fmt", "yuv420p", str(path),
    )  # fmt: skip
    return path


def frame_levels(images: np.ndarray) -> np.ndarray:
    grey = images.reshape(len(images), -1)
    assert (grey == grey[:, :1]).all(), "a ramp frame must be uniform"
    return grey[:, 0].astype(int)


@pytest.fixture(scope="module")
def ramp_levels(ramp_video: Path) -> np.ndarray:
    """Grey level of every source frame at 64x32, in decoding order (checked to be a ramp)."""
    native = extract_frames(ramp_video, fps=None)
    levels = frame_levels(native.images)
    assert len(levels) == 96 and np.all(np.diff(levels) > 0)
    return levels


def frame_numbers(images: np.ndarray, ramp_levels: np.ndarray) -> np.ndarray:
    """Name each extracted ramp frame by its source frame number."""
    levels = frame_levels(images)
    numbers = np.searchsorted(ramp_levels, levels)
    np.testing.assert_array_equal(ramp_levels[numbers], levels)
    return numbers


def test_synthetic_one_fps_selects_the_computed_frames(ramp_video: Path, ramp_levels: np.ndarray) -> None:
    table = extract_frames(ramp_video, fps=1.0)
    kept = vfr_selection(96, Fraction(1, 24), Fraction(1))
    assert kept == [0, 9, 33, 57, 81]
    np.testing.assert_array_equal(frame_numbers(table.images, ramp_levels), kept)
    np.testing.assert_allclose(table.timestamp_s, np.array(kept) / 24, rtol=0, atol=1e-9)


def test_synthetic_native_rate_keeps_every_frame(ramp_video: Path) -> None:
    table = extract_frames(ramp_video, fps=None, size=None)
    assert table.images.shape == (96, 48, 96)
    # unscaled, the level is the full-range value of luma 16 + 2 n
    expected = np.round(np.arange(96) * 2 * 255 / 219)
    np.testing.assert_allclose(frame_levels(table.images), expected, atol=1)
    np.testing.assert_allclose(table.timestamp_s, np.arange(96) / 24, rtol=0, atol=1e-9)


@pytest.mark.parametrize("fps", [12.0, 5.0, 2.5])
def test_synthetic_other_rates_follow_the_vfr_rule(ramp_video: Path, ramp_levels: np.ndarray, fps: float) -> None:
    table = extract_frames(ramp_video, fps=fps)
    kept = vfr_selection(96, Fraction(1, 24), Fraction(fps))
    np.testing.assert_array_equal(frame_numbers(table.images, ramp_levels), kept)
    # never more frames than the rate allows, never a duplicate
    assert len(kept) <= math.floor(4 * fps) + 1
    assert np.all(np.diff(table.timestamp_s) > 0)


def test_tie_at_the_rounding_midpoint_is_kept(tmp_path: Path) -> None:
    # at 25 fps, frame 9 (0.36 s) sits exactly on the -0.6 tick boundary; FFmpeg keeps it
    video = tmp_path / "tie.mp4"
    ffmpeg("-f", "lavfi", "-i", "testsrc=s=64x32:r=25:d=3", "-c:v", "libx264", "-pix_fmt", "yuv420p", str(video))
    table = extract_frames(video, fps=1.0)
    np.testing.assert_allclose(table.timestamp_s, [0, 0.36, 1.36, 2.36], atol=1e-9)


def test_timestamps_start_at_zero_for_a_stream_with_a_start_offset(tmp_path: Path) -> None:
    video = tmp_path / "offset.ts"  # MPEG-TS starts its clock at 1.4 s
    ffmpeg("-f", "lavfi", "-i", "testsrc=s=64x32:r=10:d=2", "-c:v", "mpeg2video", str(video))
    table = extract_frames(video, fps=None)
    assert len(table) == 20
    np.testing.assert_allclose(table.timestamp_s, np.arange(20) / 10, atol=1e-9)


def test_grey_levels_follow_the_png_route(tmp_path: Path) -> None:
    # a mid-grey source: PNG route gives full-range grey; a white frame is 255, a black one 0
    for colour, level in (("white", 255), ("black", 0), ("0x808080", 128)):
        video = tmp_path / f"{colour}.mp4"
        ffmpeg("-f", "lavfi", "-i", f"color=c={colour}:s=64x32:r=5:d=1", "-c:v", "libx264", "-qp", "0", str(video))
        table = extract_frames(video, fps=None)
        assert abs(int(np.median(table.images)) - level) <= 1, colour


def test_table_file_round_trips_and_is_byte_identical(ramp_video: Path, tmp_path: Path) -> None:
    first, second = tmp_path / "a.parquet", tmp_path / "b.parquet"
    extract_frames_to_table(ramp_video, first, fps=2.0)
    extract_frames_to_table(ramp_video, second, fps=2.0)
    assert first.read_bytes() == second.read_bytes()
    table = read_frame_table(first)
    direct = extract_frames(ramp_video, fps=2.0)
    np.testing.assert_array_equal(table.images, direct.images)
    np.testing.assert_array_equal(table.timestamp_s, direct.timestamp_s)
    assert table.recipe == direct.recipe
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.parquet", "b.parquet"]


def test_numpy_options_are_accepted(ramp_video: Path) -> None:
    table = extract_frames(ramp_video, fps=np.int64(1), size=(np.int64(64), np.int64(32)))
    assert len(table) == 5 and table.recipe["fps"] == 1.0 and table.recipe["size"] == [64, 32]


def test_progress_bar_counts_frames(ramp_video: Path, capsys) -> None:
    extract_frames(ramp_video, fps=1.0, progress=True)
    assert "5/5" in capsys.readouterr().err


# --- bad input --------------------------------------------------------------------------------


def assert_input_error(video: Path, tmp_path: Path, problem: str) -> None:
    out = tmp_path / "out" / "frames.parquet"
    with pytest.raises(InputError, match=problem) as info:
        extract_frames_to_table(video, out)
    assert info.value.path == str(video)
    assert str(info.value).startswith(str(video))
    assert not out.exists() and not any(out.parent.glob("*"))


def test_missing_file(tmp_path: Path) -> None:
    assert_input_error(tmp_path / "nope.mp4", tmp_path, "no such video file")


def test_random_bytes_are_not_a_video(tmp_path: Path) -> None:
    video = tmp_path / "junk.mp4"
    video.write_bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    assert_input_error(video, tmp_path, "not a readable video file")


def test_truncated_video_is_unreadable(ramp_video: Path, tmp_path: Path) -> None:
    video = tmp_path / "truncated.mp4"  # the index (moov) sits at the end and is cut off
    video.write_bytes(ramp_video.read_bytes()[:2000])
    assert_input_error(video, tmp_path, "not a readable video file")


def test_audio_only_file_has_no_video_stream(tmp_path: Path) -> None:
    audio = tmp_path / "tone.m4a"
    ffmpeg("-f", "lavfi", "-i", "sine=d=1", "-c:a", "aac", str(audio))
    assert_input_error(audio, tmp_path, "no video stream")


def test_video_stream_without_frames_is_an_empty_traversal(tmp_path: Path) -> None:
    video = tmp_path / "empty.avi"  # a video stream in the header, not one frame behind it
    ffmpeg("-f", "lavfi", "-i", "testsrc=s=64x32:r=10:d=1", "-vf", "select=0", "-c:v", "mpeg4", str(video))
    assert probe_video(video).width == 64
    assert_input_error(video, tmp_path, "yields no frames")


@pytest.mark.parametrize("fps", [0, -1.0, math.inf, math.nan, "1", True])
def test_bad_rate_is_rejected(fps) -> None:
    with pytest.raises(ValueError, match="fps"):
        selection_options(fps)


@pytest.mark.parametrize("size", [(64,), (0, 32), (64.0, 32), (64, -2)])
def test_bad_size_is_rejected(ramp_video: Path, size) -> None:
    with pytest.raises(ValueError, match="size"):
        extract_frames(ramp_video, size=size)
