"""The leaderboard ranks only adapters with complete viewpoint-test results."""

import pandas as pd
import pytest

from placebench.protocols.views import CROP_VIEWS, FULL, VIEWS
from placebench.reporting.report import crop_shift_table, leaderboard


def rows(adapter, auc, views=VIEWS, pairs=("a-b", "b-a")):
    return [
        {"protocol": "seasons", "pair": pair, "adapter": adapter, "label": adapter.upper(), "view": v,
         "auc_pr": auc, "recall_at_100_precision": 0.1, "f1_max": 0.5, "recall_at_1": auc / (1 + i),
         "match_accuracy": 0.5}
        for pair in pairs
        for i, v in enumerate(views)
    ]


def test_ranking_by_auc_and_refusal_without_crops():
    table = pd.DataFrame(rows("sad", 0.4) + rows("seqslam", 0.8) + rows("hog", 0.9, views=VIEWS[:3]))
    board, unranked = leaderboard(table, protocol="seasons", adapters=["sad", "seqslam", "hog"])
    assert list(board["adapter"]) == ["seqslam", "sad"]
    assert list(board["rank"]) == [1, 2]
    assert set(unranked) == {"hog"}
    assert "a-b:crop48-s2" in unranked["hog"] and "b-a:crop48-s6" in unranked["hog"]
    assert board.loc[0, "R@1 crop s6"] == pytest.approx(0.8 / 6)


def test_adapter_missing_from_one_pair_is_unranked():
    table = pd.DataFrame(rows("sad", 0.4) + rows("seqslam", 0.8, pairs=("a-b",)))
    board, unranked = leaderboard(table, protocol="seasons", adapters=["sad", "seqslam"])
    assert list(board["adapter"]) == ["sad"]
    assert all(entry.startswith("b-a:") for entry in unranked["seqslam"])


def test_crop_shift_table_orders_views():
    table = pd.DataFrame(rows("sad", 0.6))
    crops = crop_shift_table(table, protocol="seasons")
    assert list(crops.columns) == ["adapter", FULL, *CROP_VIEWS]
    assert crops.loc[0, "crop48-s1"] == pytest.approx(0.6 / 3)


def test_markdown_shows_user_text_as_text():
    from placebench.reporting.report import Section, _markdown

    hostile = "<script>alert(1)</script> | *bold* [link](http://x) $5 and $10"
    table = pd.DataFrame({"adapter": [hostile], "R@1": [0.5]})
    page = _markdown(f"report: {hostile}", [Section(hostile, hostile, table=table, notes=[hostile])])
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "\\|" in page and "\\*bold\\*" in page and "\\[link\\](http://x)" in page and "\\$5" in page
    table_lines = [line for line in page.splitlines() if line.startswith("|")]
    assert all(line.count("|") - line.count("\\|") == 3 for line in table_lines), table_lines


def test_figure_labels_are_never_parsed_as_math(tmp_path):
    from placebench.reporting.report import _crop_figure

    # with math text on, "$\undefined$" makes the figure fail to draw ("Unknown symbol")
    table = pd.DataFrame([{"adapter": r"costs $\undefined$ per frame", FULL: 0.5,
                           **{view: 0.4 for view in CROP_VIEWS}}])
    _crop_figure(table, path=tmp_path / "crop.png", title=r"$\alsoundefined$")
    assert (tmp_path / "crop.png").stat().st_size > 0
