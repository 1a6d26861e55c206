"""Conditions of query frames: near-black, stationary, segment."""

import numpy as np

from placebench.evaluation.conditions import query_conditions


def test_conditions_hand_made():
    frames = np.stack([np.full((4, 4), v, np.uint8) for v in (10, 100, 101, 180, 15, 15)])
    found = query_conditions(frames)
    # means 10, 100, 101, 180, 15, 15: below 16 is near-black
    np.testing.assert_array_equal(found["near_black"], [True, False, False, False, True, True])
    # differences to the next frame 90, 1, 79, 165, 0: frames 1-2 and 4-5 stood still
    np.testing.assert_array_equal(found["stationary"], [False, True, True, False, True, True])
    # ten segments of six queries: query i is in segment floor(10 i / 6)
    np.testing.assert_array_equal(found["segment"], [0, 1, 3, 5, 6, 8])


def test_condition_tables_pool_known_positive_queries():
    import pandas as pd

    from placebench.reporting.report import condition_tables

    # one adapter, four queries: q0 near-black and right, q1 stationary and wrong, q2 other and
    # right, q3 other without a true match (not counted)
    queries = pd.DataFrame({
        "protocol": "seasons", "pair": "a-b", "adapter": "sad", "view": "full", "query": [0, 1, 2, 3],
        "known": True, "positive": [True, True, True, False], "correct": [True, False, True, False],
        "near_black": [True, False, False, False], "stationary": [False, True, False, False],
        "segment": [0, 2, 5, 7],
    })
    by_condition, by_segment = condition_tables(queries, protocol="seasons", adapters=["sad"], labels={"sad": "SAD"})
    row = by_condition.iloc[0]
    assert row["adapter"] == "SAD"
    assert row["R@1 all (n = 3)"] == 2 / 3
    assert row["R@1 near-black (n = 1)"] == 1.0 and row["R@1 stationary (n = 1)"] == 0.0
    assert row["R@1 other (n = 1)"] == 1.0
    assert by_segment.iloc[0]["1"] == 1.0 and by_segment.iloc[0]["3"] == 0.0 and np.isnan(by_segment.iloc[0]["2"])
