"""Fuzzing the readers of user files: whatever bytes a PNG, a JPEG or a GPS log holds, the reader
either returns well-formed data or raises InputError naming the file, never anything else.

Bounded for CI (``PLACEBENCH_FUZZ_EXAMPLES`` examples per test, 150 by default) and derandomised,
so a CI run is repeatable; raise the count for a longer hunt.
"""

from __future__ import annotations

import os
import warnings

import cv2
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from placebench.data.gps import HEADER, read_gps_log
from placebench.data.images import read_image_folder
from placebench.errors import InputError

EXAMPLES = int(os.environ.get("PLACEBENCH_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

_VALID = {
    ".png": cv2.imencode(".png", np.arange(64 * 32, dtype=np.uint8).reshape(32, 64))[1].tobytes(),
    ".jpg": cv2.imencode(".jpg", np.arange(64 * 32, dtype=np.uint8).reshape(32, 64))[1].tobytes(),
}


@st.composite
def damaged(draw, valid: bytes) -> bytes:
    """A valid image file cut short, with bytes overwritten, or with random bytes appended."""
    data = bytearray(valid)
    cut = draw(st.integers(0, len(data)))
    data = data[:cut] if draw(st.booleans()) else data
    for _ in range(draw(st.integers(0, 8))):
        if data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data) + draw(st.binary(max_size=64))


@FUZZ
@given(suffix=st.sampled_from(sorted(_VALID)), data=st.data())
def test_image_reader_never_crashes(tmp_path_factory, suffix, data):
    folder = tmp_path_factory.mktemp("images")
    (folder / f"frame1{suffix}").write_bytes(_VALID[suffix])
    payload = data.draw(st.one_of(damaged(_VALID[suffix]), st.binary(max_size=512)))
    (folder / f"frame2{suffix}").write_bytes(payload)
    try:
        table = read_image_folder(folder)
    except InputError as exc:
        assert exc.path in (str(folder), str(folder / f"frame2{suffix}")), exc
        return
    assert table.images.dtype == np.uint8 and table.images.shape == (2, 32, 64)


_FIELD = st.one_of(st.integers(-10**12, 10**12).map(str), st.floats(allow_nan=True).map(str),
                   st.text(max_size=6), st.just(""))
_ROW = st.lists(_FIELD, min_size=0, max_size=8).map(",".join)
_GOOD_ROW = st.builds(lambda t, lat, lon: f"{t},{lat},{lon},0,0,0", st.integers(0, 23595999),
                      st.integers(-9_000_000, 9_000_000), st.integers(-18_000_000, 18_000_000))


@FUZZ
@given(header=st.one_of(st.just(HEADER), st.text(max_size=40)),
       rows=st.lists(st.one_of(_ROW, _GOOD_ROW, st.text(max_size=30)), max_size=30),
       newline=st.sampled_from(["\n", "\r", "\r\n"]), tail=st.binary(max_size=32))
def test_gps_reader_never_crashes(tmp_path_factory, header, rows, newline, tail):
    path = tmp_path_factory.mktemp("gps") / "log.csv"
    path.write_bytes(newline.join([header, *rows]).encode("utf-8", errors="surrogatepass") + tail)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log = read_gps_log(path)
    except InputError as exc:
        assert exc.path == str(path), exc
        return
    assert len(log.time_s) >= 1 and np.all(np.diff(log.time_s) > 0)
    assert np.all(np.abs(log.lat_deg) <= 90) and np.all(np.abs(log.lon_deg) <= 180)
