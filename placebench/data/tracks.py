"""GPS tracks of your own recordings: GPX files and the GPS of GoPro videos (GPMF telemetry),
read into :class:`~placebench.data.gps.GpsLog` and aligned to frame timestamps as the NRK logs are.

- :func:`read_gpx`: every track point with a time (``gpxpy``); ``time_s`` is seconds since
  midnight UTC of the first point's day. Points without a time, and points not later than the last
  kept one, are dropped and counted; an unreadable file is an InputError naming it.
- :func:`read_gopro_gps`: the GPS5 samples of a GoPro video's ``gpmd`` data stream, read with
  FFmpeg (``-c copy``: packets and their times) and parsed here (KLV: a four-character key, a
  type byte, a size byte, a big-endian repeat count, the payload padded to 4 bytes; ``DEVC`` and
  ``STRM`` nest). A packet's samples are spread evenly over the packet's time span (the container
  gives it; a packet without a duration ends where the next one, or the video, does);
  ``time_s`` is seconds of video time. Packets whose ``GPSF`` says no fix are dropped and counted.
- :func:`frame_positions_from_track`: positions at frame timestamps (s from the video's start),
  ``clock_offset_s`` being the track's clock at the video's t = 0.
"""

from __future__ import annotations

import re
import struct
import subprocess
from pathlib import Path

import numpy as np

from placebench.data.gps import GpsLog, Positions, interpolate_positions
from placebench.errors import InputError

SECONDS_PER_DAY = 86_400.0


def _log(time_s, lat, lon, *, source, counts: dict[str, int], n_rows: int) -> GpsLog:
    time_s, lat, lon = (np.asarray(v, dtype=np.float64) for v in (time_s, lat, lon))
    keep = np.ones(len(time_s), bool)
    last = -np.inf
    for i, t in enumerate(time_s):  # strictly increasing, as interpolation needs
        keep[i] = t > last
        last = max(last, t) if keep[i] else last
    counts = {**counts, "not_increasing": int((~keep).sum())}
    if not keep.any():
        raise InputError(source, "holds no GPS fix with a time")
    time_s, lat, lon = time_s[keep], lat[keep], lon[keep]
    gaps = np.diff(time_s)
    return GpsLog(time_s=time_s, lat_deg=lat, lon_deg=lon, line=np.flatnonzero(keep).astype(np.int64),
                  source=str(source), counts=counts, n_rows=n_rows, max_gap_s=float(gaps.max()) if gaps.size else 0.0)


def read_gpx(path: str | Path) -> GpsLog:
    """The track points of a GPX file (``line`` holds each kept point's 0-based number in file order)."""
    import gpxpy
    import gpxpy.gpx

    path = Path(path)
    try:
        gpx = gpxpy.parse(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise InputError(path, "GPX file not found") from exc
    except (gpxpy.gpx.GPXException, UnicodeDecodeError, ValueError) as exc:
        raise InputError(path, f"not a readable GPX file ({exc})") from exc
    points = [p for track in gpx.tracks for segment in track.segments for p in segment.points]
    if not points:
        raise InputError(path, "holds no track points")
    timed = [p for p in points if p.time is not None]
    if not timed:
        raise InputError(path, f"none of its {len(points)} track points has a time")
    first = timed[0].time
    midnight = first.replace(hour=0, minute=0, second=0, microsecond=0)
    if first.tzinfo is not None:
        midnight = midnight.astimezone(first.tzinfo)
    times = [(p.time - midnight).total_seconds() if (p.time.tzinfo is None) == (first.tzinfo is None) else np.nan
             for p in timed]
    bad = [p for p, t in zip(timed, times) if not (-90 <= p.latitude <= 90 and -180 <= p.longitude <= 180)]
    if bad:
        raise InputError(path, f"a track point lies outside the globe ({bad[0].latitude}, {bad[0].longitude})")
    return _log(times, [p.latitude for p in timed], [p.longitude for p in timed], source=path,
                counts={"points": len(points), "without_time": len(points) - len(timed)}, n_rows=len(points))


# -- GoPro GPMF -----------------------------------------------------------------------------------

_STREAM = re.compile(r"Stream #0:(\d+)[^:]*: Data: [^\n]*\(gpmd")
_DURATION = re.compile(r"Duration: (\d+):(\d+):(\d+(?:\.\d+)?)")
_TYPES = {"b": "b", "B": "B", "s": "h", "S": "H", "l": "i", "L": "I", "f": "f", "d": "d", "j": "q", "J": "Q"}


def _ffmpeg() -> str:
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def klv(payload: bytes, *, source) -> list[tuple[str, str, int, int, bytes | list]]:
    """GPMF entries ``(key, type, size, repeat, data)``; ``data`` is the entries inside for a
    nested entry (type NUL), else the raw bytes."""
    entries, at = [], 0
    while at + 8 <= len(payload):
        key = payload[at:at + 4].decode("latin-1")
        kind, size, repeat = chr(payload[at + 4]), payload[at + 5], struct.unpack(">H", payload[at + 6:at + 8])[0]
        length = size * repeat
        end = at + 8 + length
        if end > len(payload):
            raise InputError(source, f"GPMF entry {key!r} at byte {at} runs past its packet")
        data = payload[at + 8:end]
        entries.append((key, kind, size, repeat, klv(data, source=source) if kind == "\0" else data))
        at += 8 + (length + 3) // 4 * 4
    return entries


def _values(kind: str, size: int, repeat: int, data: bytes, *, source) -> np.ndarray:
    if kind not in _TYPES:
        raise InputError(source, f"GPMF type {kind!r} is not a number")
    code = _TYPES[kind]
    count = size // struct.calcsize(code)
    return np.array(struct.unpack(f">{count * repeat}{code}", data), dtype=np.float64).reshape(repeat, count)


def _gps5_of_packet(entries, *, source) -> tuple[list[np.ndarray], bool]:
    """The GPS5 sample arrays (degrees, metres...) of one packet, and whether any said no fix."""
    found, no_fix = [], False
    for key, _, _, _, data in entries:
        if key in ("DEVC", "STRM") and isinstance(data, list):
            if key == "STRM" and any(k == "GPS5" for k, *_ in data):
                scale, samples = np.ones(5), None
                for k, kind, size, repeat, raw in data:
                    if k == "SCAL":
                        scale = _values(kind, size, repeat, raw, source=source).ravel()
                    elif k == "GPSF":
                        no_fix |= int(_values(kind, size, repeat, raw, source=source).ravel()[0]) == 0
                    elif k == "GPS5":
                        samples = _values(kind, size, repeat, raw, source=source)
                if samples is not None and not no_fix:  # SCAL: one divisor per field, or one for all
                    found.append(samples / (scale[: samples.shape[1]] if scale.size > 1 else scale[0]))
            else:
                inner, inner_no_fix = _gps5_of_packet(data, source=source)
                found.extend(inner)
                no_fix |= inner_no_fix
    return found, no_fix


def read_gopro_gps(video: str | Path) -> GpsLog:
    """GPS5 fixes of a GoPro video's GPMF stream; ``time_s`` in seconds of video time."""
    video = Path(video)
    if not video.is_file():
        raise InputError(video, "video not found")
    info = subprocess.run([_ffmpeg(), "-hide_banner", "-i", str(video)], capture_output=True, text=True).stderr
    stream = _STREAM.search(info)
    if stream is None:
        raise InputError(video, "has no GPMF telemetry (gpmd) data stream")
    duration = _DURATION.search(info)
    total_s = (int(duration[1]) * 3600 + int(duration[2]) * 60 + float(duration[3])) if duration else None
    mapping = ["-v", "error", "-i", str(video), "-map", f"0:{stream[1]}", "-c", "copy"]
    listing = subprocess.run([_ffmpeg(), *mapping, "-f", "framecrc", "-"], capture_output=True, text=True)
    payload = subprocess.run([_ffmpeg(), *mapping, "-f", "data", "-"], capture_output=True)
    if listing.returncode or payload.returncode:
        raise InputError(video, f"FFmpeg could not read its GPMF stream: {(listing.stderr or '')[-300:]}")
    timebase = re.search(r"#tb 0: (\d+)/(\d+)", listing.stdout)
    tick = int(timebase[1]) / int(timebase[2]) if timebase else 1.0
    packets = [[int(v) for v in line.split(",")[1:5]] for line in listing.stdout.splitlines()
               if line and not line.startswith("#")]
    if sum(p[3] for p in packets) != len(payload.stdout):
        raise InputError(video, "its GPMF packets and their listed sizes disagree")
    times, lat, lon, at, no_fix_packets, n_samples = [], [], [], 0, 0, 0
    for k, (_, pts, duration_ticks, size) in enumerate(packets):
        start = pts * tick
        span = duration_ticks * tick
        if span <= 0:
            span = (packets[k + 1][1] * tick if k + 1 < len(packets) else (total_s or start)) - start
        samples, no_fix = _gps5_of_packet(klv(payload.stdout[at:at + size], source=video), source=video)
        at += size
        no_fix_packets += int(no_fix)
        for block in samples:
            n = len(block)
            n_samples += n
            times.extend(start + span * np.arange(n) / n)
            lat.extend(block[:, 0])
            lon.extend(block[:, 1])
    if not times:
        raise InputError(video, f"its GPMF stream holds no GPS5 fix ({len(packets)} packets, {no_fix_packets} "
                                "without a fix)")
    return _log(times, lat, lon, source=video, counts={"packets": len(packets), "no_fix_packets": no_fix_packets},
                n_rows=n_samples)


def frame_positions_from_track(log: GpsLog, frame_times_s: np.ndarray, *, clock_offset_s: float = 0.0,
                               max_gap_s: float = 3.0) -> Positions:
    """Positions of frames at ``frame_times_s`` (float (N,), seconds from the video's start): the
    track's position at ``clock_offset_s + t``, linear between fixes, NaN outside the track or in a
    gap longer than ``max_gap_s`` (:func:`placebench.data.gps.interpolate_positions`)."""
    return interpolate_positions(log, np.asarray(frame_times_s, dtype=np.float64) + float(clock_offset_s),
                                 max_gap_s=max_gap_s)
