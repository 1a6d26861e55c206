"""Damaged videos are errors, never fewer or damaged frames: a truncated MP4 whose index is at the
front (``-movflags +faststart``, the common web layout), corrupted bytes in the middle, and a
decode that ends long before the container's duration."""

from __future__ import annotations

import random
import subprocess

import numpy as np
import pytest

from placebench.data.frames import VideoInfo, _check_coverage, extract_frames, ffmpeg_exe
from placebench.errors import InputError


@pytest.fixture(scope="module")
def web_video(tmp_path_factory):
    """A 6 s, 25 fps H.264 MP4 with its index at the front, made by FFmpeg from its test pattern."""
    path = tmp_path_factory.mktemp("video") / "web.mp4"
    subprocess.run(
        [ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-f", "lavfi", "-i", "testsrc2=size=320x180:rate=25",
         "-t", "6", "-c:v", "libx264", "-preset", "superfast", "-g", "25", "-pix_fmt", "yuv420p",
         "-movflags", "+faststart", str(path)],
        check=True,
    )
    return path


def truncated(source, out, fraction=0.5):
    data = source.read_bytes()
    out.write_bytes(data[: int(len(data) * fraction)])
    return out


def corrupted(source, out, seed=1):
    data = bytearray(source.read_bytes())
    rng = random.Random(seed)
    middle = len(data) // 2
    for i in range(middle, middle + 20000, 97):
        data[i] = rng.randrange(256)
    out.write_bytes(bytes(data))
    return out


def test_the_intact_video_decodes_every_frame(web_video):
    table = extract_frames(web_video, fps=None)
    assert len(table) == 150 and table.timestamp_s[-1] == pytest.approx(5.96)


@pytest.mark.parametrize("fps", [1.0, None, 12.0])
def test_truncated_faststart_mp4_is_an_error_with_the_time_range(web_video, tmp_path, fps):
    bad = truncated(web_video, tmp_path / "cut.mp4")
    with pytest.raises(InputError, match=r"damaged: frames decode up to \d+\.\d\d s of 6\.00 s") as info:
        extract_frames(bad, fps=fps)
    assert info.value.path == str(bad)
    assert "FFmpeg (exit" in str(info.value) and "reported: " in str(info.value)


@pytest.mark.parametrize("fps", [1.0, None])
def test_corrupted_bytes_in_the_middle_are_an_error(web_video, tmp_path, fps):
    bad = corrupted(web_video, tmp_path / "corrupt.mp4")
    with pytest.raises(InputError, match=r"damaged: frames decode up to \d+\.\d\d s of 6\.00 s") as info:
        extract_frames(bad, fps=fps)
    assert info.value.path == str(bad)


def test_a_decode_ending_before_the_container_duration_is_refused(tmp_path):
    info = VideoInfo(path="v.mp4", width=64, height=32, fps=25.0, duration_s=10.0)
    _check_coverage(np.array([0.0, 4.0, 9.96]), info, fps=None, path=tmp_path / "v.mp4")
    _check_coverage(np.array([0.0, 4.0, 8.5]), info, fps=1.0, path=tmp_path / "v.mp4")  # the last 1 s tick
    with pytest.raises(InputError, match=r"truncated or damaged: frames decode only up to 5\.20 s.*10\.00 s"):
        _check_coverage(np.array([0.0, 5.2]), info, fps=None, path=tmp_path / "v.mp4")


def test_real_clip_truncated_or_corrupted(shared_dir, tmp_path):
    clip = shared_dir / "data" / "video" / "max-heromode.mp4"
    web = tmp_path / "web.mp4"
    subprocess.run([ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-i", str(clip), "-map", "0:v", "-map", "0:a", "-c", "copy",
                    "-movflags", "+faststart", str(web)], check=True)
    assert len(extract_frames(web, fps=None)) == 315
    for bad in (truncated(web, tmp_path / "cut.mp4"), corrupted(web, tmp_path / "corrupt.mp4")):
        with pytest.raises(InputError, match=r"damaged: frames decode up to \d+\.\d\d s of 10\.5\d s") as info:
            extract_frames(bad, fps=None)
        assert info.value.path == str(bad)
