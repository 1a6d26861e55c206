"""GPX tracks and the GPS of GoPro videos (GPMF), aligned to frame times with a clock offset; on
small files the tests make (a GPX, a video with a GPMF data track muxed by FFmpeg) and on the
real GoPro clip where it is present."""

import struct
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest

from placebench.data.tracks import frame_positions_from_track, klv, read_gopro_gps, read_gpx
from placebench.errors import InputError

GPX = """<?xml version="1.0" encoding="UTF-8"?>
<gpx version="1.1" creator="test" xmlns="http://www.topografix.com/GPX/1/1">
  <trk><trkseg>
    <trkpt lat="52.0000" lon="13.0000"><time>2024-05-01T10:00:00Z</time></trkpt>
    <trkpt lat="52.0010" lon="13.0020"><time>2024-05-01T10:00:10Z</time></trkpt>
    <trkpt lat="52.0030" lon="13.0020"><time>2024-05-01T10:00:20Z</time></trkpt>
    <trkpt lat="52.0040" lon="13.0020"></trkpt>
  </trkseg></trk>
</gpx>
"""


def test_gpx_points_give_positions_at_frame_times(tmp_path):
    path = tmp_path / "walk.gpx"
    path.write_text(GPX)
    log = read_gpx(path)
    np.testing.assert_allclose(log.time_s, [36000, 36010, 36020])  # seconds since midnight UTC
    assert log.counts["without_time"] == 1
    # the video starts at 10:00:02 on the track's clock: frames at 0, 3, 13 and 30 s
    positions = frame_positions_from_track(log, np.array([0.0, 3.0, 13.0, 30.0]), clock_offset_s=36002,
                                           max_gap_s=15)
    # 10:00:02 is 2/10 of the way to the second point, 10:00:05 half way, 10:00:15 half way on, 10:00:32 after the end
    np.testing.assert_allclose(positions.lat_deg[:3], [52.0002, 52.0005, 52.0020], atol=1e-9)
    np.testing.assert_allclose(positions.lon_deg[:3], [13.0004, 13.0010, 13.0020], atol=1e-9)
    assert np.isnan(positions.lat_deg[3]) and positions.counts["outside_log"] == 1


@pytest.mark.parametrize("text, message", [
    (GPX[: len(GPX) // 2], "not a readable GPX file"),
    ("this is not xml", "not a readable GPX file"),
    (GPX.replace("<time>", "<!--").replace("</time>", "-->"), "none of its 4 track points has a time"),
    ('<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"></gpx>', "no track points"),
])
def test_malformed_gpx_names_the_file(tmp_path, text, message):
    path = tmp_path / "bad.gpx"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as info:
        read_gpx(path)
    assert str(path) in str(info.value)


def entry(key, kind, size, repeat, data):
    body = key.encode() + kind.encode() + bytes([size]) + struct.pack(">H", repeat) + data
    return body + b"\0" * (-len(data) % 4)


def gps_payload(samples, *, fix=3):
    scale = [10_000_000, 10_000_000, 1000, 1000, 100]
    gps5 = b"".join(struct.pack(">5i", *(int(round(v * s)) for v, s in zip(row, scale))) for row in samples)
    stream = (entry("GPSF", "L", 4, 1, struct.pack(">I", fix)) + entry("SCAL", "l", 4, 5, struct.pack(">5i", *scale))
              + entry("GPS5", "l", 20, len(samples), gps5))
    strm = entry("STRM", "\0", 4, len(stream) // 4, stream)
    return entry("DEVC", "\0", 4, len(strm) // 4, strm)


def video_with_gpmf(tmp_path, payload, *, name="clip.mov"):
    data = tmp_path / "gpmf.bin"
    data.write_bytes(payload)
    out = tmp_path / name
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", "-f", "lavfi", "-i",
                    "testsrc=size=64x32:rate=10:duration=2", "-f", "data", "-i", str(data), "-map", "0:v",
                    "-map", "1:0", "-c:v", "mpeg4", "-c:d", "copy", "-tag:d", "gpmd", str(out)], check=True)
    return out


def test_gpmf_klv_nests_and_pads():
    payload = gps_payload([(52.0, 13.0, 40.0, 1.0, 1.0)])
    (devc,) = klv(payload, source="x")
    assert devc[0] == "DEVC"
    (strm,) = devc[4]
    assert [k for k, *_ in strm[4]] == ["GPSF", "SCAL", "GPS5"]


def test_gopro_video_with_a_gpmf_track_gives_frame_positions(tmp_path):
    samples = [(52.0 + 0.0001 * i, 13.0 + 0.0002 * i, 40.0, 1.5, 1.5) for i in range(4)]
    log = read_gopro_gps(video_with_gpmf(tmp_path, gps_payload(samples)))
    # one packet spanning the 2 s video: its 4 samples at 0, 0.5, 1 and 1.5 s
    np.testing.assert_allclose(log.time_s, [0, 0.5, 1.0, 1.5], atol=1e-6)
    np.testing.assert_allclose(log.lat_deg, [52.0, 52.0001, 52.0002, 52.0003], atol=1e-7)
    np.testing.assert_allclose(log.lon_deg, [13.0, 13.0002, 13.0004, 13.0006], atol=1e-7)
    positions = frame_positions_from_track(log, np.array([0.0, 0.25, 1.2]))
    np.testing.assert_allclose(positions.lat_deg, [52.0, 52.00005, 52.00024], atol=1e-7)
    shifted = frame_positions_from_track(log, np.array([0.0, 1.2]), clock_offset_s=0.5)
    np.testing.assert_allclose(shifted.lat_deg[0], 52.0001, atol=1e-7)
    assert np.isnan(shifted.lat_deg[1])  # 1.7 s lies after the last fix


def test_gopro_without_fix_or_without_a_gpmf_track_is_refused(tmp_path):
    video = video_with_gpmf(tmp_path, gps_payload([(52.0, 13.0, 40.0, 1.0, 1.0)], fix=0))
    with pytest.raises(InputError, match="holds no GPS5 fix .*1 without a fix") as info:
        read_gopro_gps(video)
    assert str(video) in str(info.value)
    plain = tmp_path / "plain.mp4"
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", "-f", "lavfi", "-i",
                    "testsrc=size=64x32:rate=10:duration=1", "-c:v", "mpeg4", str(plain)], check=True)
    with pytest.raises(InputError, match="has no GPMF telemetry"):
        read_gopro_gps(plain)


def test_real_gopro_clip_gps(shared_dir):
    video = shared_dir / "data" / "video" / "max-heromode.mp4"
    log = read_gopro_gps(video)
    # the data README: GPS5 at about 18 Hz over the 10.5 s clip
    assert 17 <= len(log) / 10.54 <= 19
    assert np.all(np.diff(log.time_s) > 0) and log.time_s[0] >= 0 and log.time_s[-1] <= 10.54
    assert np.all((log.lat_deg > -90) & (log.lat_deg < 90)) and np.ptp(log.lat_deg) < 0.01  # a handheld clip
    frames = np.arange(315) / 29.97
    positions = frame_positions_from_track(log, frames, max_gap_s=1)
    assert positions.counts["positioned"] == int(np.count_nonzero(frames <= log.time_s[-1]))
