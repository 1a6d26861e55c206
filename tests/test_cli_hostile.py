"""``placebench match`` against hostile input, through the real command: every fault gives a
non-zero exit, one line that names the file or adapter and the fault, no traceback, and no
output file (or, for links and special files, the right one)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from placebench.adapters.testing import synthetic_route
from plugin_helpers import install_plugin

SCRIPT = shutil.which("placebench", path=str(Path(sys.executable).parent))


def run_cli(*args: str, env: dict[str, str] | None = None, prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    command = [SCRIPT] if SCRIPT else [sys.executable, "-m", "placebench.cli"]
    return subprocess.run([*prefix, *command, *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=120)


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> tuple[Path, Path]:
    """A 40-frame route as database and, with slight noise, as query (64x32 PNGs)."""
    root = tmp_path_factory.mktemp("pair")
    images = synthetic_route(40, seed=3)
    noisy = np.clip(images.astype(np.int16) + np.random.default_rng(4).integers(-3, 4, images.shape), 0, 255)
    for name, frames in (("db", images), ("query", noisy.astype(np.uint8))):
        (root / name).mkdir()
        for i, image in enumerate(frames):
            assert cv2.imwrite(str(root / name / f"frame{i:03d}.png"), image)
    return root / "db", root / "query"


def assert_refused(result, *fragments: str, code: int | None = None) -> None:
    assert result.returncode != 0, result.stdout
    if code is not None:
        assert result.returncode == code, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    for fragment in fragments:
        assert fragment in result.stderr, result.stderr


@pytest.mark.parametrize("options, fragments", [
    (["--R", "0"], ["R = 0", "nothing matches"]),
    (["--rwindow", "1000"], ["adapter 'seqslam'", "Rwindow = 1000", "database of 40"]),
    (["--vmax", "1e9"], ["trajectories", "GiB", "narrow the velocity range"]),
    (["--set", "ds=100000000000000000000"], ["trajectories", "GiB"]),
    (["--db-crop", "-5,1,64,32", "--query-crop", "1,1,64,32"], ["-5,1,64,32", "outside the 64x32 image"]),
    (["--db-crop", "10,1,5,32", "--query-crop", "10,1,5,32"], ["10,1,5,32", "inverted"]),
    (["--db-crop", "1,1,5,5", "--query-crop", "1,1,5,5"], ["adapter 'seqslam'", "smaller than one 8x8 patch"]),
    (["--db-crop", "1,1,1,1", "--query-crop", "1,1,1,1"], ["adapter 'seqslam'", "smaller than one 8x8 patch"]),
])
def test_parameters_that_would_match_nothing_or_nonsense_are_refused(pair, tmp_path, options, fragments):
    out = tmp_path / "m.csv"
    result = run_cli("match", "seqslam", str(pair[0]), str(pair[1]), "-o", str(out), *options)
    assert_refused(result, *fragments)
    assert not out.exists()


def test_hog_on_a_crop_smaller_than_a_block_names_the_adapter(pair, tmp_path):
    out = tmp_path / "m.csv"
    result = run_cli("match", "hog", str(pair[0]), str(pair[1]), "-o", str(out),
                     "--db-crop", "1,1,3,3", "--query-crop", "1,1,3,3")
    assert_refused(result, "adapter 'hog'", "3x3 image is smaller than one 16x16 block", code=1)
    assert not out.exists()


@pytest.mark.parametrize("make, fault", [
    (lambda path: path.write_bytes(b""), "is an empty file (0 bytes)"),
    (lambda path: path.mkdir(), "is a directory, not an image"),
    (lambda path: path.symlink_to(path.parent / "gone.png"), "is a broken symbolic link"),
    (lambda path: os.mkfifo(path), "is not a regular file"),
])
def test_a_bad_entry_in_an_image_folder_is_named(pair, tmp_path, make, fault):
    db = tmp_path / "db"
    shutil.copytree(pair[0], db)
    make(db / "frame999.png")
    result = run_cli("match", "sad", str(db), str(pair[1]), "-o", str(tmp_path / "m.csv"))
    assert_refused(result, str(db / "frame999.png"), fault, code=1)
    assert not (tmp_path / "m.csv").exists()


def test_unpadded_names_give_the_same_matches_as_padded_ones(pair, tmp_path):
    unpadded = tmp_path / "unpadded"
    unpadded.mkdir()
    for path in sorted(pair[1].iterdir()):
        shutil.copy(path, unpadded / f"frame{int(path.stem.removeprefix('frame'))}.png")
    padded_out, unpadded_out = tmp_path / "padded.csv", tmp_path / "unpadded.csv"
    assert run_cli("match", "seqslam", str(pair[0]), str(pair[1]), "-o", str(padded_out)).returncode == 0
    result = run_cli("match", "seqslam", str(pair[0]), str(unpadded), "-o", str(unpadded_out))
    assert result.returncode == 0, result.stderr
    padded, unpadded_matches = pd.read_csv(padded_out), pd.read_csv(unpadded_out)
    pd.testing.assert_frame_equal(padded, unpadded_matches)
    # a near-identical route: the sequence search finds the right frame (within one) for every matched query
    matched = padded.dropna()
    assert len(matched) == 30 and (abs(matched.matched_db_index - matched.query_index) <= 1).all()


def test_output_through_a_symlink_replaces_the_target_and_keeps_the_link(pair, tmp_path):
    target = tmp_path / "target.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    result = run_cli("match", "sad", str(pair[0]), str(pair[1]), "-o", str(link))
    assert result.returncode == 0, result.stderr
    assert link.is_symlink() and target.read_text().startswith("query_index,matched_db_index,score\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "target.csv"]


def test_output_to_a_character_device_leaves_it_a_device(pair, tmp_path):
    # a private node of the null device (not /dev/null itself, which a broken writer would destroy)
    device = tmp_path / "null"
    try:
        os.mknod(device, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("creating a device node needs root")
    result = run_cli("match", "sad", str(pair[0]), str(pair[1]), "-o", str(device))
    assert result.returncode == 0, result.stderr
    assert device.is_char_device()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]


def test_output_to_a_fifo_streams_the_csv(pair, tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    received: list[str] = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_text()), daemon=True)
    reader.start()
    result = run_cli("match", "sad", str(pair[0]), str(pair[1]), "-o", str(fifo))
    reader.join(timeout=60)
    assert result.returncode == 0, result.stderr
    assert fifo.is_fifo() and received and received[0].count("\n") == 41


@pytest.mark.parametrize("where, fragment", [
    ("directory", "is a directory"),
    ("under_a_file", "is a regular file, not a folder"),
])
def test_output_that_cannot_be_a_file_is_refused(pair, tmp_path, where, fragment):
    (tmp_path / "plain.txt").write_text("a file")
    out = tmp_path if where == "directory" else tmp_path / "plain.txt" / "m.csv"
    result = run_cli("match", "sad", str(pair[0]), str(pair[1]), "-o", str(out))
    assert_refused(result, str(out), fragment, code=1)
    assert (tmp_path / "plain.txt").read_text() == "a file"


def _in_private_mount(script: str) -> tuple[str, ...]:
    """A prefix that runs ``script`` (which ends by running the command given after it) as root of a
    private mount namespace, where it may mount a small tmpfs."""
    if shutil.which("unshare") is None:
        pytest.skip("unshare (util-linux) is not installed")
    probe = subprocess.run(["unshare", "-rm", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("this kernel does not allow private mount namespaces")
    return ("unshare", "-rm", "sh", "-c", script, "sh")


@pytest.mark.parametrize("mount, fragment", [
    ("mount -t tmpfs -o size=4k,ro tmpfs \"$DIR\"", "Read-only file system"),
    ("mount -t tmpfs -o size=4k tmpfs \"$DIR\" && head -c 4096 /dev/zero > \"$DIR/filler\"", "No space left"),
])
def test_read_only_or_full_file_system_is_a_clear_error(pair, tmp_path, mount, fragment):
    folder = tmp_path / "mnt"
    folder.mkdir()
    script = textwrap.dedent(f"""
        DIR={folder}
        {mount} 2>/dev/null || true
        "$@"
        code=$?
        ls -A "$DIR" | grep -v '^filler$' > "{tmp_path}/left"
        exit $code
    """)
    prefix = _in_private_mount(script)
    result = run_cli("match", "sad", str(pair[0]), str(pair[1]), "-o", str(folder / "m.csv"), prefix=prefix)
    if "mount" in result.stderr and "permission" in result.stderr.lower():
        pytest.skip("tmpfs cannot be mounted here")
    assert_refused(result, str(folder / "m.csv"), "cannot be written", fragment, code=1)
    assert (tmp_path / "left").read_text() == "", "a partial or temporary file was left behind"


def test_a_broken_adapter_package_is_named_and_the_others_still_work(pair, tmp_path):
    site = tmp_path / "site"
    env = install_plugin(site, "brokenvpr", "raise ImportError('needs a GPU library that is missing')\n",
                         package=True, entry_points={"placebench.adapters": {"broken": "brokenvpr:Broken"}})
    works = run_cli("match", "sad", str(pair[0]), str(pair[1]), "-o", str(tmp_path / "m.csv"), env=env)
    assert works.returncode == 0, works.stderr
    assert "entry point 'broken' (brokenvpr:Broken) failed to load" in works.stderr
    assert "needs a GPU library that is missing" in works.stderr
    missing = run_cli("match", "broken", str(pair[0]), str(pair[1]), "-o", str(tmp_path / "b.csv"), env=env)
    assert_refused(missing, "unknown adapter 'broken'", "failed to load: ImportError", code=2)


def test_an_unsafe_variant_name_is_left_out_and_named(pair, tmp_path):
    site = tmp_path / "site"
    install_plugin(site, "escaping", textwrap.dedent("""
        from dataclasses import dataclass
        import numpy as np
        from placebench.adapters import DistanceAdapter

        @dataclass(frozen=True)
        class P:
            pass

        class Escaping(DistanceAdapter):
            name = "escaping"
            label = "Escaping"
            Params = P
            variants = {"escaping": {}, "../../../../escaped": {}}

            def distance_matrix(self, db, query):
                return np.zeros((len(db), len(query)), np.float32)
    """), package=True,
                   entry_points={"placebench.adapters": {"escaping": "escaping:Escaping"}})
    result = run_cli("match", "../../../../escaped", str(pair[0]), str(pair[1]), "-o", str(tmp_path / "m.csv"),
                     env={"PYTHONPATH": str(site)})
    assert_refused(result, "'../../../../escaped'", "not a safe output name", code=2)
