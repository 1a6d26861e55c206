import numpy as np

from placebench.evaluation.loops import loop_closure_proposals, loop_ground_truth


def test_proposals_skip_recent_frames_and_the_first_ones():
    distances = np.array([
        [0, 1, 5, 2],
        [1, 0, 3, 9],
        [5, 3, 0, 4],
        [2, 9, 4, 0],
    ], dtype=np.float32)
    found = loop_closure_proposals(distances, exclusion_frames=1)
    # frame 0 and 1 have no allowed earlier frame; frame 2 may use 0 only; frame 3 may use 0 or 1
    np.testing.assert_array_equal(found.matched_db_index, [-1, -1, 0, 0])
    np.testing.assert_array_equal(found.score[2:], [5, 2])
    assert np.isnan(found.score[:2]).all()


def test_loop_ground_truth_needs_revisit_outside_the_window():
    # a route that comes back to its start: frames 0 and 5 at the same place, 1 and 2 close together
    xy = np.array([[0, 0], [10, 0], [12, 0], [50, 0], [np.nan, np.nan], [1, 0]], dtype=float)
    gt = loop_ground_truth(xy, radius_m=3, exclusion_frames=2)
    np.testing.assert_array_equal(gt.query_pos, [5])
    np.testing.assert_array_equal(gt.db_pos, [0])
    wide = loop_ground_truth(xy, radius_m=3, exclusion_frames=0)
    assert set(zip(wide.query_pos, wide.db_pos)) == {(2, 1), (5, 0)}
