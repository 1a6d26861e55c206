"""The readers of other benchmarks' formats: VPR-Bench's ground_truth_new.npy, the VPR tutorial's
GT.npz and UTM-named image sets, on real files where we have them and on files made here."""

import io
import pickle
import warnings

import cv2
import numpy as np
import pytest

from placebench.data.readers.tutorial import read_tutorial_npz
from placebench.data.readers.utm import read_utm_set, utm_of_name
from placebench.data.readers.vprbench import GroundTruthFileWarning, read_vprbench_npy
from placebench.errors import InputError
from placebench.truth.groundtruth import by_frame_sync, write_ground_truth
from placebench.truth.gtfiles import read_corridor_npy, read_pairs_file


def object_rows(rows):
    array = np.empty((len(rows), 2), dtype=object)
    for i, (q, refs) in enumerate(rows):
        array[i, 0], array[i, 1] = q, refs
    return array


def pairs(gt):
    return list(zip(gt.query_pos.tolist(), gt.db_pos.tolist()))


# -- VPR-Bench --------------------------------------------------------------------------------


def test_vprbench_rows_become_pairs(tmp_path):
    path = tmp_path / "ground_truth_new.npy"
    np.save(path, object_rows([(0, [0, 1]), (1, [2]), (2, [])]), allow_pickle=True)
    gt = read_vprbench_npy(path, n_db=3, n_query=3)
    assert pairs(gt) == [(0, 0), (0, 1), (1, 2)]
    assert gt.has_true_match().tolist() == [True, True, False]


def test_vprbench_out_of_range_is_refused_or_clipped_by_option(tmp_path):
    path = tmp_path / "ground_truth_new.npy"
    np.save(path, object_rows([(0, [0, 1]), (1, [1, 3]), (2, [2, 3, 4])]), allow_pickle=True)
    with pytest.raises(InputError, match=r"rows 1, 2 name 3 reference indices outside 0\.\.2 .*\(3, 4\)") as info:
        read_vprbench_npy(path, n_db=3, n_query=3)
    assert str(path) in str(info.value)
    with pytest.warns(GroundTruthFileWarning, match=r"rows 1, 2 name 3 reference indices") as caught:
        gt = read_vprbench_npy(path, n_db=3, n_query=3, out_of_range="clip")
    assert str(path) in str(caught[0].message)
    assert pairs(gt) == [(0, 0), (0, 1), (1, 1), (2, 2)]
    assert gt.counts["dropped_out_of_range"] == 3


def test_vprbench_query_index_outside_is_always_refused(tmp_path):
    path = tmp_path / "gt.npy"
    np.save(path, object_rows([(0, [0]), (5, [1])]), allow_pickle=True)
    with pytest.raises(InputError, match="row 1: query index 5 outside 0..1"):
        read_vprbench_npy(path, n_db=2, n_query=2, out_of_range="clip")


class _Exploit:
    def __reduce__(self):
        return (print, ("pickled code ran",))


def test_vprbench_never_runs_pickled_code(tmp_path, capsys):
    path = tmp_path / "gt.npy"
    array = object_rows([(0, [0])])
    array[0, 1] = [_Exploit()]
    body = io.BytesIO()
    np.save(body, array, allow_pickle=True)
    path.write_bytes(body.getvalue())
    with pytest.raises(InputError, match="refusing to load builtins.print"):
        read_vprbench_npy(path, n_db=1, n_query=1)
    assert "pickled code ran" not in capsys.readouterr().out
    path.write_bytes(pickle.dumps([1, 2]))
    with pytest.raises(InputError, match="not a numpy ground-truth array"):
        read_vprbench_npy(path, n_db=1, n_query=1)


def test_corridor_through_the_vprbench_reader_gives_the_converters_table(shared_dir, tmp_path):
    source = shared_dir / "data" / "corridor" / "ground_truth_new.npy"
    converted = read_corridor_npy(source, n_db=111, n_query=111)
    read = read_pairs_file(source, fmt="vpr-bench", n_db=111, n_query=111)
    write_ground_truth(converted, tmp_path / "converter.parquet")
    write_ground_truth(read, tmp_path / "vprbench.parquet")
    assert (tmp_path / "converter.parquet").read_bytes() == (tmp_path / "vprbench.parquet").read_bytes()
    assert len(read) == len(converted) > 111


def test_gardens_point_vprbench_file_defect_is_named(shared_dir):
    source = shared_dir / "data" / "gardens-point-walking" / "ground-truth" / "vpr-bench_ground_truth_new.npy"
    with pytest.raises(InputError, match=r"rows 198, 199 name 3 reference indices outside 0\.\.199 of a "
                                         r"200-image database \(200, 201\)") as info:
        read_vprbench_npy(source, n_db=200, n_query=200)
    assert str(source) in str(info.value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gt = read_vprbench_npy(source, n_db=200, n_query=200, out_of_range="clip")
    assert len([w for w in caught if issubclass(w.category, GroundTruthFileWarning)]) == 1
    # rows are i-2..i+2: once 200 and 201 are dropped, exactly frame sync within 2 on 200 frames:
    # 3 + 4 + 196 * 5 + 4 + 3 = 994 pairs
    frames = np.arange(200)
    assert pairs(gt) == pairs(by_frame_sync(frames, frames, tolerance_frames=2))
    assert len(gt) == 994


# -- the VPR tutorial's GT.npz ------------------------------------------------------------------


def test_tutorial_matrices_are_database_by_query(tmp_path):
    hard = np.zeros((3, 2), bool)  # 3 database images, 2 queries
    hard[2, 0] = True
    soft = hard.copy()
    soft[1, 0] = soft[0, 1] = True
    path = tmp_path / "GT.npz"
    np.savez(path, GThard=hard, GTsoft=soft)
    found = read_tutorial_npz(path, n_db=3, n_query=2)
    assert pairs(found.hard) == [(0, 2)]
    assert pairs(found.soft) == [(0, 1), (0, 2), (1, 0)]
    assert (found.hard.n_db, found.hard.n_query) == (3, 2)


@pytest.mark.parametrize("arrays, message", [
    ({"GThard": np.eye(2, dtype=bool)}, "has no GTsoft matrix"),
    ({"GThard": np.eye(2, dtype=bool), "GTsoft": np.ones((3, 2), bool)}, r"GTsoft has shape \(3, 2\)"),
    ({"GThard": np.eye(2, dtype=bool), "GTsoft": np.zeros((2, 2), bool)}, "GThard holds 2 pairs that GTsoft lacks"),
    ({"GThard": np.eye(2) * 0.5, "GTsoft": np.ones((2, 2), bool)}, "not a boolean matrix"),
    ({"GThard": np.array([[None, 1], [1, None]], dtype=object), "GTsoft": np.ones((2, 2), bool)},
     "not a plain array"),
])
def test_bad_tutorial_file_is_named(tmp_path, arrays, message):
    path = tmp_path / "GT.npz"
    np.savez(path, **arrays)
    with pytest.raises(InputError, match=message) as info:
        read_tutorial_npz(path, n_db=2, n_query=2)
    assert str(path) in str(info.value)


def test_gardens_point_tutorial_file(shared_dir):
    source = shared_dir / "data" / "gardens-point-walking" / "ground-truth" / "vpr-tutorial_GT.npz"
    found = read_tutorial_npz(source, n_db=200, n_query=200)
    frames = np.arange(200)
    # the data's README: GThard is the identity, GTsoft within 8 frames
    assert pairs(found.hard) == [(i, i) for i in range(200)]
    assert pairs(found.soft) == pairs(by_frame_sync(frames, frames, tolerance_frames=8))
    assert pairs(read_pairs_file(source, fmt="vpr-tutorial", n_db=200, n_query=200)) == pairs(found.hard)


# -- UTM-named images -------------------------------------------------------------------------


def utm_image(folder, east, north, zone="10@S", tail="37.7@-122.4@pano"):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"@{east}@{north}@{zone}@{tail}@.jpg"
    cv2.imwrite(str(path), np.full((8, 8), 100, np.uint8))
    return path


def test_utm_name_fields():
    assert utm_of_name("@551234.50@4181234.25@10@S@37.77@-122.41@x@.jpg") == (551234.5, 4181234.25, "10S")
    with pytest.raises(InputError, match="not @UTM_east@UTM_north"):
        utm_of_name("image001.jpg")
    with pytest.raises(InputError, match="are not numbers"):
        utm_of_name("@east@4181234@10@S@.jpg")


def test_utm_positives_within_25_m_and_a_soft_radius(tmp_path):
    for east, north in ((1000, 5000), (1030, 5000), (1000, 5025), (1020, 5020)):
        utm_image(tmp_path / "database", east, north)
    utm_image(tmp_path / "queries", 1000, 5000)
    utm_image(tmp_path / "queries", 1000, 5100)
    found = read_utm_set(tmp_path, soft_radius_m=30)
    names = [p.name.split("@")[1:3] for p in found.db_files]
    assert names == [["1000", "5000"], ["1000", "5025"], ["1020", "5020"], ["1030", "5000"]]
    # query 0 at (1000, 5000): 0 m, 25 m (inclusive), 28.28 m, 30 m; query 1 is 75 m or more from all
    assert pairs(found.hard) == [(0, 0), (0, 1)]
    assert pairs(found.soft) == [(0, 0), (0, 1), (0, 2), (0, 3)]
    assert found.zone == "10S"


def test_utm_mixed_zones_are_refused(tmp_path):
    utm_image(tmp_path / "database", 1000, 5000)
    utm_image(tmp_path / "queries", 1000, 5000, zone="11@S")
    with pytest.raises(InputError, match=r"several UTM zones \(10S, 11S\)"):
        read_utm_set(tmp_path)


def utm_case(tmp_path, *, query_zone="10@S", bad_name=None):
    """build_case of a benchmark with ground truth of kind utm on folders made here."""
    import yaml

    from placebench.data.frametable import write_frame_table
    from placebench.data.images import read_image_folder
    from placebench.pipeline import build_case
    from placebench.protocols.benchmark import load_benchmark

    utm_image(tmp_path / "data" / "database", 1000, 5000)
    utm_image(tmp_path / "data" / "database", 1040, 5000)
    utm_image(tmp_path / "data" / "queries", 1010, 5000, zone=query_zone)
    if bad_name:
        cv2.imwrite(str(tmp_path / "data" / "queries" / bad_name), np.full((8, 8), 100, np.uint8))
    definition = tmp_path / "utm.yaml"
    definition.write_text(yaml.safe_dump({
        "name": "utm", "title": "utm", "dataset": "utm", "adapters": ["sad"],
        "traversals": {"database": {"images": "database"}, "queries": {"images": "queries"}},
        "ground_truth": {"kind": "utm", "soft_radius_m": 30},
        "protocols": {"p": {"kind": "season_pairs", "pairs": [["database", "queries"]]}}}))
    bench = load_benchmark(definition)
    frames = {}
    for name in ("database", "queries"):
        frames[name] = tmp_path / f"{name}.parquet"
        write_frame_table(read_image_folder(tmp_path / "data" / name, size=(64, 32), order="name"), frames[name])
    out = {key: tmp_path / "case" / f"{key}.parquet" for key in ("db", "query", "gt", "soft")}
    build_case(bench, bench.cases()[0], db_frames=frames["database"], query_frames=frames["queries"],
               db_images=tmp_path / "data" / "database", query_images=tmp_path / "data" / "queries",
               out_db=out["db"], out_query=out["query"], out_gt=out["gt"], out_soft=out["soft"])
    return out


def test_utm_case_has_hard_and_soft_truth(tmp_path):
    from placebench.truth.groundtruth import read_ground_truth

    out = utm_case(tmp_path)
    # the query at 1010 m east: database 1000 (10 m) within 25 m, 1040 (30 m) within the soft 30 m only
    assert pairs(read_ground_truth(out["gt"])) == [(0, 0)]
    assert pairs(read_ground_truth(out["soft"])) == [(0, 0), (0, 1)]


def test_utm_case_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="not @UTM_east@UTM_north") as info:
        utm_case(tmp_path / "a", bad_name="image001.jpg")
    assert "image001.jpg" in str(info.value)
    with pytest.raises(InputError, match="UTM zone 11S, the database's") as info:
        utm_case(tmp_path / "b", query_zone="11@S")
    assert str(tmp_path / "b" / "data" / "queries") in str(info.value)
    assert not (tmp_path / "a" / "case").exists() and not (tmp_path / "b" / "case").exists()


# -- hard and soft tolerances of the rules ------------------------------------------------------


def test_frame_sync_and_position_take_a_hard_and_a_soft_tolerance():
    from placebench.truth.softtruth import frame_sync_hard_soft, position_hard_soft

    frames = np.arange(5)
    truth = frame_sync_hard_soft(frames, frames, tolerance_frames=0, soft_tolerance_frames=1)
    assert pairs(truth.hard) == [(i, i) for i in range(5)]
    assert len(truth.soft) == 5 + 2 * 4  # the diagonal and its two neighbours
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [30.0, 0.0]])
    truth = position_hard_soft(xy, xy[:1], radius_m=5, soft_radius_m=10)
    assert pairs(truth.hard) == [(0, 0)] and pairs(truth.soft) == [(0, 0), (0, 1)]
    with pytest.raises(ValueError, match="soft radius 4 is smaller than the hard one 5"):
        position_hard_soft(xy, xy[:1], radius_m=5, soft_radius_m=4)
