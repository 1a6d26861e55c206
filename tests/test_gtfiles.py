"""Ground truth from other people's files: pairs CSV and the Corridor dataset's pickled array."""

import numpy as np
import pytest

from placebench.errors import InputError
from placebench.truth.gtfiles import read_corridor_npy, read_pairs_csv


def test_pairs_csv(tmp_path):
    path = tmp_path / "gt.csv"
    path.write_text("query_index,db_index\n0,1\n0,2\n2,2\n0,1\n")
    gt = read_pairs_csv(path, n_db=3, n_query=3)
    np.testing.assert_array_equal(gt.query_pos, [0, 0, 2])
    np.testing.assert_array_equal(gt.db_pos, [1, 2, 2])
    np.testing.assert_array_equal(gt.has_true_match(), [True, False, True])


@pytest.mark.parametrize(
    "text, message",
    [
        ("q,d\n0,1\n", "expected the header"),
        ("query_index,db_index\n0,7\n", "database index 7 outside 0..2"),
        ("query_index,db_index\n5,0\n", "query index 5 outside 0..2"),
        ("query_index,db_index\n0,x\n", "row 2 is not two whole numbers"),
        ("query_index,db_index\n0,1.5\n", "row 2 is not two whole numbers"),
    ],
)
def test_bad_pairs_csv_names_the_file(tmp_path, text, message):
    path = tmp_path / "gt.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as info:
        read_pairs_csv(path, n_db=3, n_query=3)
    assert str(path) in str(info.value)


def corridor_like(rows):
    array = np.empty((len(rows), 2), dtype=object)
    for i, (q, refs) in enumerate(rows):
        array[i, 0], array[i, 1] = q, refs
    return array


def test_corridor_array_round_trip(tmp_path):
    path = tmp_path / "gt.npy"
    np.save(path, corridor_like([(0, [0, 1]), (1, [1, 2, 3]), (2, [])]), allow_pickle=True)
    gt = read_corridor_npy(path, n_db=4, n_query=3)
    np.testing.assert_array_equal(gt.query_pos, [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(gt.db_pos, [0, 1, 1, 2, 3])


def test_corridor_wrong_shape_and_count(tmp_path):
    path = tmp_path / "gt.npy"
    np.save(path, np.zeros((3, 3)), allow_pickle=True)
    with pytest.raises(InputError, match="shape"):
        read_corridor_npy(path, n_db=4, n_query=3)
    np.save(path, corridor_like([(0, [0]), (1, [1])]), allow_pickle=True)
    with pytest.raises(InputError, match="2 rows for 3 query images"):
        read_corridor_npy(path, n_db=4, n_query=3)


class _Evil:
    def __reduce__(self):
        return (print, ("pickle code ran",))


def test_corridor_pickle_cannot_run_code(tmp_path, capsys):
    path = tmp_path / "evil.npy"
    np.save(path, corridor_like([(0, [_Evil()])]), allow_pickle=True)
    with pytest.raises(InputError, match="refusing to load builtins.print"):
        read_corridor_npy(path, n_db=1, n_query=1)
    assert "pickle code ran" not in capsys.readouterr().out


def test_real_corridor_ground_truth(shared_dir):
    gt = read_corridor_npy(shared_dir / "data/corridor/ground_truth_new.npy", n_db=111, n_query=111)
    assert gt.n_query == 111 and gt.has_true_match().all()
    np.testing.assert_array_equal(gt.true_matches(1), [0, 1, 2, 3])


def test_convert_gt_command(tmp_path, shared_dir):
    from placebench.cli import main
    from placebench.truth.gtfiles import read_pairs_csv

    out = tmp_path / "gt.csv"
    source = shared_dir / "data/corridor/ground_truth_new.npy"
    assert main(["convert-gt", "corridor", str(source), "--n-db", "111", "--n-query", "111", "-o", str(out)]) == 0
    converted = read_pairs_csv(out, n_db=111, n_query=111)
    original = read_corridor_npy(source, n_db=111, n_query=111)
    np.testing.assert_array_equal(converted.query_pos, original.query_pos)
    np.testing.assert_array_equal(converted.db_pos, original.db_pos)
    bad = tmp_path / "bad.csv"
    assert main(["convert-gt", "corridor", str(source), "--n-db", "111", "--n-query", "100", "-o", str(bad)]) == 1
    assert not bad.exists()
