"""``placebench match``: reproduces the original on Nordland, explains every option, and refuses
bad input with one line naming the file, a non-zero exit code and no CSV."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from placebench.cli import main


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """The console script as a user runs it (falls back to ``python -m`` when not on PATH)."""
    script = shutil.which("placebench", path=str(Path(sys.executable).parent))
    command = [script] if script else [sys.executable, "-m", "placebench.cli"]
    return subprocess.run([*command, *args], capture_output=True, text=True)


def route(folder, count=16, size=(64, 32), seed=0):
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    world = rng.integers(0, 256, (size[1], size[0] + 3 * count), dtype=np.uint8)
    for i in range(count):
        assert cv2.imwrite(str(folder / f"images-{i + 1:05d}.png"), world[:, 3 * i : 3 * i + size[0]])
    return folder


def test_reproduces_nordland_1788(shared_dir, tmp_path):
    data = shared_dir / "data" / "nordland-64x32"
    out = tmp_path / "m.csv"
    result = run_cli("match", "seqslam", str(data / "summer"), str(data / "winter"), "-o", str(out))
    assert result.returncode == 0, result.stderr
    ours = pd.read_csv(out)
    golden = pd.read_csv(shared_dir / "golden" / "openseqslam" / "nordland-1788" / "matches.csv")
    assert list(ours.columns) == ["query_index", "matched_db_index", "score"]
    np.testing.assert_array_equal(ours["query_index"], np.arange(1788))
    same_index = ours["matched_db_index"].fillna(-1).to_numpy() == golden["matched_db_index"].fillna(-1).to_numpy()
    same_score = np.array([f"{a:.9g}" == f"{b:.9g}" for a, b in zip(ours["score"], golden["score"])])
    for q in np.flatnonzero(~(same_index & same_score)):
        print(f"query {q}: ours {ours.iloc[q].tolist()}, original {golden.iloc[q].tolist()}")
    assert (same_index & same_score).all()
    assert out.read_text().splitlines()[1] == "0,NaN,NaN"


def test_crop_options_reproduce_the_viewpoint_experiment(shared_dir, tmp_path):
    data = shared_dir / "data" / "nordland-64x32"
    out = tmp_path / "shift2.csv"
    code = main(
        ["match", "seqslam", str(data / "summer"), str(data / "winter"), "-o", str(out),
         "--db-crop", "9,1,56,32", "--query-crop", "11,1,58,32"]
    )
    assert code == 0
    ours = pd.read_csv(out)
    golden = pd.read_csv(shared_dir / "golden" / "openseqslam" / "nordland-1788-crop48" / "shift2.csv")
    same_index = (ours["matched_db_index"].fillna(-1) == golden["matched_db_index"].fillna(-1)).to_numpy()
    same_score = np.array([f"{a:.9g}" == f"{b:.9g}" for a, b in zip(ours["score"], golden["score"])])
    assert (same_index & same_score).all(), np.flatnonzero(~(same_index & same_score))


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["match", "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for option in ("--db-crop", "--query-crop", "--patch-size", "--R", "--ds", "--vmin", "--vmax", "--rwindow",
                   "--contrast-enhancement", "--no-patch-normalisation", "--flat-tiles-to-127",
                   "--velocity-corrected-match", "--set", "-o", "ALGORITHM", "DB_DIR", "QUERY_DIR"):
        assert option in text
    assert "1-based, inclusive" in text and "NaN" in text
    result = run_cli("match", "--help")
    assert result.returncode == 0 and "--velocity-corrected-match" in result.stdout


def test_options_reach_the_algorithm(tmp_path, capsys):
    db, query = route(tmp_path / "db", 30), route(tmp_path / "q", 30, seed=0)
    out = tmp_path / "m.csv"
    assert main(["match", "seqslam", str(db), str(query), "-o", str(out), "--ds", "4", "--rwindow", "2"]) == 0
    table = pd.read_csv(out)
    assert table["matched_db_index"].isna().sum() == 4  # ds/2 = 2 unmatched at each end
    assert main(["match", "seq(sad)", str(db), str(query), "-o", str(out), "--ds", "5", "--set", "flat_tiles_to_127=true"]) == 0
    assert "ds = 5 is odd" in capsys.readouterr().err
    assert pd.read_csv(out)["matched_db_index"].isna().sum() == 6


def expect_refusal(capsys, args, out, *needles):
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code != 0
    assert len(err.splitlines()) == 1, err
    for needle in needles:
        assert needle in err
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}*"))


def test_mixed_image_sizes_are_refused(tmp_path, capsys):
    db, query = route(tmp_path / "db"), route(tmp_path / "q")
    assert cv2.imwrite(str(db / "images-00099.png"), np.zeros((40, 80), np.uint8))
    out = tmp_path / "out" / "m.csv"
    expect_refusal(capsys, ["match", "seqslam", str(db), str(query), "-o", str(out)], out, "images-00099.png", "one size")


@pytest.mark.parametrize("threads", ["1", "2"])
def test_with_both_folders_bad_the_database_is_named(tmp_path, capsys, monkeypatch, threads):
    # the two folders are read at once on the kernel threads; the error is the one a reading in
    # order meets first
    monkeypatch.setenv("PLACEBENCH_THREADS", threads)
    db, query = route(tmp_path / "db"), route(tmp_path / "q")
    (db / "images-00012.png").write_bytes(b"not a png")
    (query / "images-00003.png").write_bytes(b"not a png")
    out = tmp_path / "m.csv"
    expect_refusal(capsys, ["match", "seqslam", str(db), str(query), "-o", str(out)], out, str(db / "images-00012.png"))


def test_database_and_query_of_different_sizes_after_crop_are_refused(tmp_path, capsys):
    db, query = route(tmp_path / "db"), route(tmp_path / "q")
    out = tmp_path / "m.csv"
    expect_refusal(capsys, ["match", "seqslam", str(db), str(query), "-o", str(out), "--db-crop", "1,1,48,32"], out, str(query))


def test_folders_with_other_sizes_are_resized_not_refused(tmp_path):
    db, query = route(tmp_path / "db", 16), route(tmp_path / "q", 16, size=(128, 64))
    out = tmp_path / "m.csv"
    assert main(["match", "seqslam", str(db), str(query), "-o", str(out)]) == 0
    assert len(pd.read_csv(out)) == 16


def test_too_few_images_are_refused(tmp_path, capsys):
    db, query = route(tmp_path / "db", 20), route(tmp_path / "q", 10)
    out = tmp_path / "m.csv"
    expect_refusal(capsys, ["match", "seqslam", str(db), str(query), "-o", str(out)], out, str(query), "ds + 1 = 11")
    expect_refusal(capsys, ["match", "seqslam", str(query), str(db), "-o", str(out)], out, str(query), "has 10 images")


def test_unreadable_file_is_refused(tmp_path, capsys):
    db, query = route(tmp_path / "db"), route(tmp_path / "q")
    (query / "images-00003.png").write_bytes(b"not a png")
    out = tmp_path / "m.csv"
    expect_refusal(capsys, ["match", "seqslam", str(db), str(query), "-o", str(out)], out, "images-00003.png", "not a readable")


def test_empty_folder_is_refused(tmp_path, capsys):
    db = route(tmp_path / "db")
    (tmp_path / "empty").mkdir()
    out = tmp_path / "m.csv"
    expect_refusal(capsys, ["match", "seqslam", str(db), str(tmp_path / "empty"), "-o", str(out)], out, "empty", "no images")


def test_crop_outside_the_image_is_refused(tmp_path, capsys):
    db, query = route(tmp_path / "db"), route(tmp_path / "q")
    out = tmp_path / "m.csv"
    expect_refusal(
        capsys, ["match", "seqslam", str(db), str(query), "-o", str(out), "--query-crop", "10,1,70,32"], out, str(query), "outside"
    )


@pytest.mark.parametrize(
    "options, needle",
    [
        (["--ds", "0"], "ds"),
        (["--ds", "-4"], "ds"),
        (["--vmin", "1.3", "--vmax", "1.2"], "velocity range"),
        (["--R", "3"], "contrast window"),
        (["--set", "no_such=1"], "no_such"),
    ],
)
def test_bad_parameters_are_refused(tmp_path, capsys, options, needle):
    db, query = route(tmp_path / "db"), route(tmp_path / "q")
    out = tmp_path / "m.csv"
    expect_refusal(capsys, ["match", "seqslam", str(db), str(query), "-o", str(out), *options], out, needle)


def test_unknown_algorithm_is_refused(tmp_path, capsys):
    db, query = route(tmp_path / "db"), route(tmp_path / "q")
    out = tmp_path / "m.csv"
    expect_refusal(capsys, ["match", "no-such-algorithm", str(db), str(query), "-o", str(out)], out, "no-such-algorithm")


def test_an_existing_csv_survives_a_failed_run(tmp_path, capsys):
    db, query = route(tmp_path / "db"), route(tmp_path / "q", 5)
    out = tmp_path / "m.csv"
    out.write_text("previous results\n")
    assert main(["match", "seqslam", str(db), str(query), "-o", str(out)]) != 0
    assert out.read_text() == "previous results\n"
