"""Frame extraction from video with FFmpeg, as in the Nordland paper.

The paper extracted its frames with

    avconv -i VIDEO -r 1 -vsync vfr -s 64x32 -vf lutyuv="u=128:v=128" images-%05d.png

``lutyuv=u=128:v=128`` sets both chroma planes to neutral (a grey image that keeps the luma),
``-s 64x32`` appends a scaler to the filter chain (FFmpeg's default bicubic), and ``-r 1`` with
``-vsync vfr`` selects the frames. Current FFmpeg no longer has ``-vsync`` and refuses ``-r``
together with a variable-rate frame mode, so this module spells the same selection as

    -map 0:V:0 -vf lutyuv=u=128:v=128 -s 64x32 -fps_mode vfr -enc_time_base 1:R

for a rate of R frames per second (R = 1 for the paper). ``-r R`` did two things in FFmpeg 5.1:
it set the encoder time base to 1/R, and with ``-vsync vfr`` FFmpeg then sent a decoded frame to
the encoder only if it did not land on an already used tick of that time base. ``-enc_time_base``
sets the time base alone, and ``-fps_mode vfr`` is the old ``-vsync vfr``, so the pair selects the
same frames. The selection rule, in ticks of 1/R with ``next`` the next free tick (0 at first) and
``d`` the source frame duration in ticks (1/native rate): a frame at source time ``t`` (ticks)
is dropped when ``t + d - next < -0.6`` and kept otherwise (a tie at exactly -0.6 is kept:
FFmpeg nudges timestamps off the midpoint); a kept frame takes tick ``next``, or ``round(t)``
when ``t + d - next > 0.6`` (after a gap in the video), and ``next`` becomes that tick plus one. At 1 fps from 29.97 fps video this keeps the first frame, then the
first frame after 0.367 s, 1.368 s, 2.369 s and so on: one frame per second, never a duplicate.
With ``fps=None`` every decoded frame is kept (``-fps_mode passthrough``); any other positive
rate uses the rule above with R = ``fps``.

Pixels. FFmpeg's PNG encoder receives ``rgb24`` from an 8-bit YUV source, so the frames are read
as ``rawvideo`` ``rgb24`` through a pipe, in one FFmpeg run, and converted to grey with OpenCV's
``RGB2GRAY`` (exact here: the chroma is neutral, so R = G = B and the grey value equals each
channel). This equals reading the PNGs the paper's command writes; asking FFmpeg for ``gray``
instead converts the colour range differently and differs by up to 6 grey levels.

Timestamps. Each frame's timestamp is the presentation time of the source frame it came from, in
seconds from the start of the file (FFmpeg's ``-stats_enc_pre`` reports it per encoded frame as
an exact integer in the source time base), not the tick it was given in the output.
"""

from __future__ import annotations

import math
import numbers
import re
import subprocess
import tempfile
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import ffmpeg
import imageio_ffmpeg
import numpy as np
from tqdm import tqdm

from placebench.data.frametable import FrameTable, sha256_file, write_frame_table
from placebench.errors import InputError

PAPER_COMMAND = 'avconv -r 1 -vsync vfr -s 64x32 -vf lutyuv="u=128:v=128"'
GREY_FILTER = "lutyuv=u=128:v=128"
STATS_FORMAT = "{n} {ni} {ptsi} {tbi}"
READ_BATCH = 256


@dataclass(frozen=True)
class VideoInfo:
    """Stream facts of a video file, as reported by ``ffmpeg -i``.

    ``width``/``height`` are the decoded size after FFmpeg's automatic rotation;
    ``fps`` and ``duration_s`` are None where FFmpeg does not report them.
    """

    path: str
    width: int
    height: int
    fps: float | None
    duration_s: float | None


def ffmpeg_exe() -> str:
    """Path of the FFmpeg binary shipped in the imageio-ffmpeg wheel."""
    return imageio_ffmpeg.get_ffmpeg_exe()


@lru_cache(maxsize=1)
def ffmpeg_version() -> str:
    """First line of ``ffmpeg -version``, e.g. ``ffmpeg version n9.0.2-...``."""
    out = subprocess.run([ffmpeg_exe(), "-version"], capture_output=True, text=True, check=True)
    return out.stdout.splitlines()[0].split(" Copyright")[0].strip()


def _ffmpeg_url(path: Path) -> str:
    # The file: protocol keeps FFmpeg from reading a colon in the name as a protocol prefix.
    return f"file:{path}"


def probe_video(video: str | Path) -> VideoInfo:
    """Read the first video stream's size, frame rate and the duration from ``ffmpeg -i``.

    Raises InputError naming the file if it is missing, unreadable or has no video stream
    (cover art in an audio file does not count as video).
    """
    path = Path(video)
    if not path.is_file():
        raise InputError(path, "no such video file")
    run = subprocess.run(
        [ffmpeg_exe(), "-hide_banner", "-nostdin", "-i", _ffmpeg_url(path)],
        capture_output=True,
        text=True,
        errors="replace",
    )
    report = run.stderr
    if "Input #0" not in report:
        raise InputError(path, f"not a readable video file (FFmpeg: {_last_line(report)})")
    lines = report.splitlines()
    video_lines = [
        i for i, line in enumerate(lines) if re.search(r"Stream #0:\d+.*: Video: ", line) and "(attached pic)" not in line
    ]
    if not video_lines:
        raise InputError(path, "the file has no video stream")
    first = video_lines[0]
    stream_line = lines[first]
    size = re.search(r"(?<!\w)([1-9]\d{0,4})x([1-9]\d{0,4})(?!\w)", stream_line.split(": Video: ", 1)[1])
    if size is None:
        raise InputError(path, f"FFmpeg reports no frame size for the video stream ({stream_line.strip()})")
    width, height = int(size.group(1)), int(size.group(2))
    if _rotation_deg(lines[first + 1 :]) % 180 == 90:
        width, height = height, width
    rate = re.search(r"([\d.]+)(k?) fps", stream_line) or re.search(r"([\d.]+)(k?) tbr", stream_line)
    fps = float(rate.group(1)) * (1000 if rate.group(2) else 1) if rate else None
    duration = re.search(r"Duration: (\d+):(\d+):(\d+(?:\.\d+)?)", report)
    duration_s = (
        int(duration.group(1)) * 3600 + int(duration.group(2)) * 60 + float(duration.group(3)) if duration else None
    )
    return VideoInfo(path=str(path), width=width, height=height, fps=fps, duration_s=duration_s)


def _rotation_deg(lines_after_stream: list[str]) -> int:
    for line in lines_after_stream:
        if "Stream #" in line:
            break
        found = re.search(r"rotation of (-?[\d.]+) degrees", line)
        if found:
            return round(float(found.group(1))) % 360
    return 0


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else "no message"


def selection_options(fps: float | None) -> dict[str, str]:
    """FFmpeg output options that select frames at ``fps`` (None: every frame), see module doc."""
    if fps is None:
        return {"fps_mode": "passthrough"}
    if isinstance(fps, bool) or not (isinstance(fps, numbers.Real) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive finite number or None, got {fps!r}")
    rate = Fraction(fps).limit_denominator(100_000)
    return {"fps_mode": "vfr", "enc_time_base": f"{rate.denominator}:{rate.numerator}"}


def _check_size(size: tuple[int, int] | None) -> None:
    if size is None:
        return
    if len(size) != 2 or not all(isinstance(s, (int, np.integer)) and s > 0 for s in size):
        raise ValueError(f"size must be (width, height) of positive integers or None, got {size!r}")


def extract_frames(
    video: str | Path,
    *,
    fps: float | None = 1.0,
    size: tuple[int, int] | None = (64, 32),
    colour: bool = False,
    progress: bool = False,
) -> FrameTable:
    """Extract grey frames (or, with ``colour``, RGB frames) from the first video stream of
    ``video``, as the paper did.

    Parameters
    ----------
    video : path of the video file.
    fps : frames per second to select (1.0 is the paper's); None keeps every frame (native rate).
    size : (width, height) of the output frames; None keeps the decoded size.
    progress : show a tqdm progress bar.

    Returns
    -------
    FrameTable with ``images`` uint8 (N, height, width) (colour: (N, height, width, 3)),
    ``frame_index`` int64 (N,) = 0..N-1 in
    extraction order, ``timestamp_s`` float64 (N,) = source presentation time in seconds,
    ``source_sha256`` (N,) and the recipe (options, FFmpeg version, checksum).

    Raises InputError naming the file when it is missing, unreadable, has no video stream or
    yields no frames.
    """
    _check_size(size)
    options = selection_options(fps)
    info = probe_video(video)
    path = Path(video)
    width, height = (int(size[0]), int(size[1])) if size is not None else (info.width, info.height)
    output_options: dict[str, Any] = {**options, **({} if colour else {"vf": GREY_FILTER}), "f": "rawvideo",
                                      "pix_fmt": "rgb24"}
    if size is not None:
        output_options["s"] = f"{width}x{height}"
    with tempfile.TemporaryDirectory(prefix="placebench-frames-") as tmp:
        stats_path = Path(tmp) / "stats.txt"
        command = (
            ffmpeg.input(_ffmpeg_url(path))["V:0"]
            .output("pipe:", stats_enc_pre=_ffmpeg_url(stats_path), stats_enc_pre_fmt=STATS_FORMAT, **output_options)
            .global_args("-hide_banner", "-nostdin", "-xerror", "-loglevel", "error")
            .compile(cmd=ffmpeg_exe())
        )
        bar = tqdm(total=_expected_frames(info, fps), unit="frame", desc=path.name, disable=not progress)
        with bar:
            chunks, returncode, errors = _read_grey_frames(command, path, width, height, bar, colour=colour)
        stats = stats_path.read_text() if stats_path.exists() else ""

    if "Unrecognized option" in errors:
        raise RuntimeError(f"this FFmpeg is too old for -fps_mode/-enc_time_base/-stats_enc_pre: {_last_line(errors)}")

    n_frames = sum(len(c) for c in chunks)
    if n_frames == 0:
        raise InputError(path, f"the video stream yields no frames (empty traversal; FFmpeg: {_last_line(errors)})")
    if returncode != 0 or errors.strip():
        try:
            decoded = _parse_timestamps(stats, path)
        except InputError:
            decoded = np.empty(0)
        raise InputError(path, f"the video is damaged: {_decoded_span(decoded, info)}; FFmpeg (exit {returncode}) "
                               f"reported: {_first_line(errors)}")
    timestamps = _parse_timestamps(stats, path)
    if len(timestamps) != n_frames:
        raise InputError(path, f"FFmpeg reported {len(timestamps)} frame times for {n_frames} frames")
    _check_coverage(timestamps, info, fps=fps, path=path)

    digest = sha256_file(path)
    recipe = {
        "tool": "ffmpeg",
        "ffmpeg_version": ffmpeg_version(),
        "paper_command": PAPER_COMMAND,
        "fps": float(fps) if fps is not None else None,
        "size": [int(width), int(height)] if size is not None else None,
        "filter": None if colour else GREY_FILTER,
        "ffmpeg_output_options": {key: output_options[key] for key in sorted(output_options)},
        "stream": "0:V:0",
        "pixel_route": "rawvideo rgb24 (what the PNG encoder receives)" + ("" if colour else " -> grey by OpenCV RGB2GRAY"),
        "timestamps": "source presentation time of each selected frame, seconds from the start of the file",
        "source": str(video),
        "source_sha256": digest,
        "source_fps": info.fps,
        "source_duration_s": info.duration_s,
    }
    return FrameTable(
        images=np.concatenate(chunks),
        frame_index=np.arange(n_frames, dtype=np.int64),
        timestamp_s=timestamps,
        source_sha256=np.full(n_frames, digest, dtype=object),
        recipe=recipe,
    )


def _read_grey_frames(
    command: list[str], path: Path, width: int, height: int, bar: tqdm, *, colour: bool = False
) -> tuple[list[np.ndarray], int, str]:
    """Run FFmpeg, reading rgb24 frames from its stdout in batches and converting them to grey
    (unless ``colour``).

    Returns the batches (each uint8 (k, height, width), colour (k, height, width, 3)), FFmpeg's
    exit status and its errors.
    """
    frame_bytes = width * height * 3
    chunks: list[np.ndarray] = []
    with tempfile.TemporaryFile() as log:
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=log)
        try:
            while block := process.stdout.read(frame_bytes * READ_BATCH):
                if len(block) % frame_bytes:
                    raise InputError(path, "FFmpeg stopped in the middle of a frame")
                rgb = np.frombuffer(block, np.uint8).reshape(-1, width, 3)
                chunks.append(rgb.reshape(-1, height, width, 3).copy() if colour
                              else cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).reshape(-1, height, width))
                bar.update(len(chunks[-1]))
            bar.total = bar.n
        finally:
            process.stdout.close()
            returncode = process.wait()
        log.seek(0)
        errors = log.read().decode(errors="replace")
    return chunks, returncode, errors


def _first_line(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[0] if lines else "no message"


def _decoded_span(timestamps: np.ndarray, info: VideoInfo) -> str:
    total = f" of {info.duration_s:.2f} s" if info.duration_s else ""
    if len(timestamps) == 0 or not np.isfinite(timestamps[-1]):
        return f"no frame could be decoded{total}"
    return f"frames decode up to {timestamps[-1]:.2f} s{total}; from there on it fails"


#: Slack (s) of the coverage check beyond one frame interval: audio may outlast the video a little.
COVERAGE_SLACK_S = 1.0


def _check_coverage(timestamps: np.ndarray, info: VideoInfo, *, fps: float | None, path: Path) -> None:
    """Refuse a decode that ends well before the container's duration (a truncated file).

    The last kept frame must lie within one output frame interval (plus
    :data:`COVERAGE_SLACK_S`) of the end the container reports.
    """
    if info.duration_s is None or not np.isfinite(timestamps[-1]):
        return
    native = info.fps or fps or 1.0
    rate = native if fps is None else min(float(fps), native)
    end = float(timestamps[-1]) + 1.0 / rate
    if end + COVERAGE_SLACK_S < info.duration_s:
        raise InputError(
            path, f"the video is truncated or damaged: frames decode only up to {timestamps[-1]:.2f} s, but the "
                  f"container says it lasts {info.duration_s:.2f} s ({timestamps[-1]:.2f}-{info.duration_s:.2f} s "
                  f"missing)")


def _expected_frames(info: VideoInfo, fps: float | None) -> int | None:
    if info.duration_s is None:
        return None
    rate = info.fps if fps is None else (min(fps, info.fps) if info.fps else fps)
    return math.floor(info.duration_s * rate) + 1 if rate else None


def _parse_timestamps(stats: str, path: Path) -> np.ndarray:
    """Source times (seconds) from ``-stats_enc_pre`` lines ``n ni ptsi tbi``."""
    times = []
    for line in stats.splitlines():
        fields = line.split()
        if len(fields) != 4:
            raise InputError(path, f"unexpected FFmpeg frame statistics line {line!r}")
        _, _, pts, time_base = fields
        try:
            times.append(float(int(pts) * Fraction(time_base)))
        except (ValueError, ZeroDivisionError):
            times.append(math.nan)
    return np.asarray(times, dtype=np.float64)


def extract_frames_to_table(video: str | Path, out_path: str | Path, **options: Any) -> None:
    """Extract frames (see :func:`extract_frames` for ``options``) and write them as a frame table.

    The Parquet file appears at ``out_path`` only when extraction succeeded (atomic write).
    """
    write_frame_table(extract_frames(video, **options), out_path)
