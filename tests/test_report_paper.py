"""The report's tables in Garforth and Webb's layout (Table 2: the best variant of each method per
condition pair under the offset view; Table 3: every alternate split and offset with its step in
frames) and what each learned component was trained on, from its fit job's model.json."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from plugin_helpers import install_plugin
from workflow_helpers import TINY_BENCHMARK

from placebench.adapters.registry import registry
from placebench.data.frametable import FrameTable, write_frame_table
from placebench.errors import InputError
from placebench.protocols.benchmark import load_benchmark
from placebench.protocols.views import FULL, OFFSET40

#: A descriptor with variants of three sizes: the frame resized to SIZE x SIZE grey levels.
THUMB_ADAPTER = textwrap.dedent('''
    """Thumbnails of SIZE x SIZE grey levels, compared by squared Euclidean distance."""
    from dataclasses import dataclass

    import cv2
    import numpy as np

    from placebench.adapters import DescriptorAdapter
    from placebench.adapters.distances import squared_euclidean


    @dataclass(frozen=True)
    class ThumbParams:
        size: int = 8


    class Thumb(DescriptorAdapter):
        name, label, Params = "thumb", "Thumbnail", ThumbParams
        variants = {"thumb-s4": {"size": 4}, "thumb": {}, "thumb-s16": {"size": 16}}

        def describe(self, images):
            size = self.params.size
            return np.stack([cv2.resize(np.ascontiguousarray(i), (size, size), interpolation=cv2.INTER_AREA)
                             .astype(np.float32).ravel() for i in images])

        def compare(self, db_features, query_features, *, n_db):
            return squared_euclidean(db_features, query_features)
''')
THUMBS = ["thumb-s4", "thumb", "thumb-s16"]


@pytest.fixture
def thumb(tmp_path, monkeypatch):
    """The thumbnail adapter, installed as a plug-in and registered in this process."""
    install_plugin(tmp_path / "site", "thumbvpr", THUMB_ADAPTER,
                   entry_points={"placebench.adapters": {"thumb": "thumbvpr:Thumb"}})
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    import thumbvpr

    for variant, overrides in thumbvpr.Thumb.variants.items():
        registry().variants[variant] = (thumbvpr.Thumb, overrides)
    yield thumbvpr
    for variant in thumbvpr.Thumb.variants:
        del registry().variants[variant]


def _definition(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "paper.yaml"
    benchmark = {**{k: v for k, v in TINY_BENCHMARK.items() if k != "loop_closure"}, "name": "paper", **changes}
    path.write_text(yaml.safe_dump(benchmark, sort_keys=False))
    return path


#: top1_within_2 by (pair, adapter) under the offset view; every full-view figure is 0.99, so a
#: table that read the full images would show 99.0 everywhere.
OFFSET = {
    ("summer-winter", "thumb-s4"): 0.20, ("summer-winter", "thumb"): 0.35, ("summer-winter", "thumb-s16"): 0.30,
    ("summer-dusk", "thumb-s4"): 0.40, ("summer-dusk", "thumb"): 0.10, ("summer-dusk", "thumb-s16"): 0.40,
    ("summer-winter", "hog"): 0.126, ("summer-dusk", "hog"): 0.151,
    ("summer-winter", "sad"): float("nan"), ("summer-dusk", "sad"): 0.25,
    ("summer-winter", "seqslam"): 0.90, ("summer-dusk", "seqslam"): 0.95,
}


def _metrics() -> pd.DataFrame:
    rows = []
    for (pair, adapter), value in OFFSET.items():
        for view, figure in ((OFFSET40, value), (FULL, 0.99)):
            rows.append({"protocol": "seasons", "pair": pair, "adapter": adapter, "label": adapter.upper(),
                         "view": view, "top1_within_2": figure})
    return pd.DataFrame(rows)


def test_table2_takes_the_best_variant_of_each_method_per_pair_under_the_offset_view(thumb, tmp_path):
    from placebench.reporting.paper import method_groups, table2, table2_display, table2_methods

    bench = load_benchmark(_definition(tmp_path, adapters=["seqslam", "sad", *THUMBS, "hog", "seq(sad)"]))
    # single-image adapters only, in definition order; seqslam and seq(sad) are sequence methods
    assert table2_methods(bench) == ["sad", *THUMBS, "hog"]
    groups = method_groups(table2_methods(bench))
    assert groups == {"SAD": ["sad"], "Thumbnail": THUMBS, "HOG": ["hog"]}
    long = table2(_metrics(), protocol="seasons", pairs=["summer-winter", "summer-dusk"], view=OFFSET40, groups=groups)
    best = {(r.pair, r.method): (r.variant, r.percent) for r in long.itertuples()}
    # summer-winter: 20, 35, 30 -> thumb; summer-dusk: 40, 10, 40 -> a tie, the first listed (thumb-s4)
    assert best[("summer-winter", "Thumbnail")] == ("thumb", pytest.approx(35.0))
    assert best[("summer-dusk", "Thumbnail")] == ("thumb-s4", pytest.approx(40.0))
    assert best[("summer-winter", "HOG")] == ("hog", pytest.approx(12.6))
    assert pd.isna(best[("summer-winter", "SAD")][0]) and np.isnan(best[("summer-winter", "SAD")][1])
    shown = table2_display(long)
    assert list(shown.columns) == ["pair", "SAD", "Thumbnail", "HOG"]
    assert shown.to_dict("records") == [
        {"pair": "summer-winter", "SAD": "n/a", "Thumbnail": "35.0 (thumb)", "HOG": "12.6"},
        {"pair": "summer-dusk", "SAD": "25.0", "Thumbnail": "40.0 (thumb-s4)", "HOG": "15.1"},
    ]


def test_table2_methods_may_be_named_in_the_definition_and_must_be_its_single_image_adapters(thumb, tmp_path):
    from placebench.reporting.paper import method_groups, table2, table2_display, table2_methods

    adapters = ["seqslam", "sad", *THUMBS, "hog"]
    bench = load_benchmark(_definition(tmp_path, adapters=adapters,
                                       tables={"table2": {"methods": ["thumb-s16", "thumb-s4", "hog"]}}))
    assert table2_methods(bench) == ["thumb-s16", "thumb-s4", "hog"]
    groups = method_groups(table2_methods(bench))
    shown = table2_display(table2(_metrics(), protocol="seasons", pairs=["summer-winter", "summer-dusk"],
                                  view=OFFSET40, groups=groups))
    # thumb (35.0 on summer-winter) is not named, so the best of the two named sizes is thumb-s16's 30.0
    assert shown.to_dict("records") == [
        {"pair": "summer-winter", "Thumbnail": "30.0 (thumb-s16)", "HOG": "12.6"},
        {"pair": "summer-dusk", "Thumbnail": "40.0 (thumb-s16)", "HOG": "15.1"},
    ]
    for methods, message in ((["vlad"], "tables/table2/methods names adapters not in the benchmark's adapters: vlad"),
                             (["seqslam"], "tables/table2/methods: seqslam is not a single-image"),
                             (["hog", "hog"], "tables/table2/methods lists the same adapter twice")):
        path = _definition(tmp_path, adapters=adapters, tables={"table2": {"methods": methods}})
        with pytest.raises(InputError, match=re.escape(f"{path}: {message}")):
            load_benchmark(path)
    path = _definition(tmp_path, adapters=adapters, tables={"table2": {"columns": ["hog"]}})
    with pytest.raises(InputError, match=re.escape(f"{path}: invalid benchmark definition at tables/table2")):
        load_benchmark(path)


def test_table3_has_every_split_adapter_and_offset_with_the_step_in_frames(tmp_path):
    from placebench.reporting.paper import table3

    protocols = {
        "seasons": TINY_BENCHMARK["protocols"]["seasons"],
        # 3 s at the native rate: 75 frames of a 25 fps video
        "native": {"kind": "alternate_split", "traversal": "summer", "fps": "native", "step_s": 3,
                   "offsets": ["1/3", "2/3"]},
        # 3 s at 12 fps: 36 frames
        "resampled": {"kind": "alternate_split", "traversal": "winter", "fps": 12, "step_s": 3, "offsets": ["1/2"]},
    }
    bench = load_benchmark(_definition(tmp_path, protocols=protocols, adapters=["seqslam", "sad", "seq(sad)"]))
    values = {("native", "summer-o1of3"): {"seqslam": 0.5, "sad": 0.25, "seq-sad": 0.75},
              ("native", "summer-o2of3"): {"seqslam": 0.4, "sad": 0.125, "seq-sad": 0.625},
              ("resampled", "winter-o1of2"): {"sad": 0.375, "seq-sad": 0.875}}  # seqslam did not run here
    rows = [{"protocol": protocol, "pair": pair, "adapter": adapter, "label": adapter.upper(), "view": view,
             "top1_within_2": value if view == FULL else 0.0}
            for (protocol, pair), by in values.items() for adapter, value in by.items() for view in (FULL, OFFSET40)]
    labels = {"seqslam": "SeqSLAM", "sad": "SAD", "seq-sad": "seq(SAD)"}
    table = table3(bench, pd.DataFrame(rows), source_fps={"summer": 25.0}, labels=labels)
    assert list(table.columns) == ["split", "rate", "step (frames)", "adapter", "1/3", "1/2", "2/3"]
    got = table.astype(object).where(table.notna(), None).to_dict("records")
    assert got == [
        {"split": "summer", "rate": "native", "step (frames)": 75, "adapter": "SeqSLAM", "1/3": 50.0, "1/2": None,
         "2/3": 40.0},
        {"split": "summer", "rate": "native", "step (frames)": 75, "adapter": "SAD", "1/3": 25.0, "1/2": None,
         "2/3": 12.5},
        {"split": "summer", "rate": "native", "step (frames)": 75, "adapter": "seq(SAD)", "1/3": 75.0, "1/2": None,
         "2/3": 62.5},
        {"split": "winter", "rate": "12fps", "step (frames)": 36, "adapter": "SAD", "1/3": None, "1/2": 37.5,
         "2/3": None},
        {"split": "winter", "rate": "12fps", "step (frames)": 36, "adapter": "seq(SAD)", "1/3": None, "1/2": 87.5,
         "2/3": None},
    ]
    # without the video's frame rate, a step in seconds at the native rate is unknown, not guessed
    unknown = table3(bench, pd.DataFrame(rows), labels=labels)
    assert unknown["step (frames)"].isna().tolist() == [True, True, True, False, False]


def _frame_table(path: Path, images: np.ndarray) -> Path:
    n = len(images)
    write_frame_table(FrameTable(images, np.arange(n), np.arange(n, dtype=float), np.array(["x"] * n, dtype=object)),
                      path)
    return path


MEANFREE_ADAPTER = textwrap.dedent('''
    """The mean image of the training frames, subtracted from every frame."""
    from dataclasses import dataclass

    import numpy as np

    from placebench.adapters import DescriptorAdapter
    from placebench.adapters.distances import squared_euclidean


    @dataclass(frozen=True)
    class MeanFreeParams:
        pass


    class MeanFree(DescriptorAdapter):
        name, label, Params, variants = "meanfree", "Mean-free pixels", MeanFreeParams, {"meanfree": {}}
        fits = True

        def fit(self, training_images):
            self.load_model({"mean": training_images.reshape(len(training_images), -1).mean(axis=0)})

        def fitted_model(self):
            return {"mean": self.mean}

        def load_model(self, model):
            self.mean = np.asarray(model["mean"])

        def describe(self, images):
            if not hasattr(self, "mean"):
                raise RuntimeError("MeanFree describes only once fitted")
            return (images.reshape(len(images), -1) - self.mean).astype(np.float32)

        def compare(self, db_features, query_features, *, n_db):
            return squared_euclidean(db_features, query_features)
''')


@pytest.fixture
def meanfree(tmp_path, monkeypatch):
    install_plugin(tmp_path / "site", "meanfreevpr", MEANFREE_ADAPTER,
                   entry_points={"placebench.adapters": {"meanfree": "meanfreevpr:MeanFree"}})
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    import meanfreevpr

    registry().variants["meanfree"] = (meanfreevpr.MeanFree, {})
    yield meanfreevpr
    del registry().variants["meanfree"]


def test_trained_on_names_the_training_traversals_and_frame_counts_of_every_fitted_describer(meanfree, tmp_path):
    from placebench.adapters.fit import fit_adapter
    from placebench.adapters.testing import synthetic_route
    from placebench.reporting.paper import read_models, trained_on

    # summer-winter only: dusk, the training traversal, is no case's query
    bench = load_benchmark(_definition(tmp_path, adapters=["sad", "meanfree", "seq(meanfree)"],
                                       protocols={"seasons": {"kind": "season_pairs", "pairs": [["summer", "winter"]]}},
                                       training={"traversals": ["dusk"], "name": "evening"}))
    dusk = _frame_table(tmp_path / "dusk.parquet", synthetic_route(17))
    fit_adapter("meanfree", [dusk], out=tmp_path / "model")
    labels = {"sad": "SAD", "meanfree": "Mean-free pixels", "seq-meanfree": "seq(Mean-free pixels)"}
    table, text = trained_on(bench, read_models([tmp_path / "model"]), labels=labels)
    columns = ["learned component", "used by", "training set", "dataset", "traversal", "rate", "frames"]
    assert table[columns].to_dict("records") == [
        {"learned component": "Mean-free pixels", "used by": "Mean-free pixels, seq(Mean-free pixels)",
         "training set": "evening", "dataset": "embedded", "traversal": "dusk", "rate": "1fps", "frames": 17}]
    assert table["frame table"].tolist() == [str(dusk)]
    assert "evening': dusk of dataset embedded (17 frames at 1fps)" in text
    assert "The cases query winter; no query traversal was used for training." in text
    # a model fitted on two tables where the definition names one training traversal is refused
    fit_adapter("meanfree", [dusk, dusk], out=tmp_path / "twice")
    with pytest.raises(InputError, match="holds 2 training frame table") as raised:
        trained_on(bench, read_models([tmp_path / "twice"]), labels=labels)
    assert str(tmp_path / "twice" / "model.json") in str(raised.value)
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "model.json").write_text("{not json")
    with pytest.raises(InputError, match="is not a fitted model's provenance") as raised:
        read_models([tmp_path / "broken"])
    assert str(tmp_path / "broken" / "model.json") in str(raised.value)


def test_learned_against_handmade_names_every_case_where_a_learned_descriptor_does_not_win():
    from placebench.reporting.paper import learned_against_handmade, learned_summary

    r1 = {("seasons", "a-b"): {"netvlad": 0.80, "sad": 0.40, "hog": 0.50},
          ("seasons", "b-a"): {"netvlad": 0.50, "sad": 0.30, "hog": 0.50},   # a tie is not a win
          ("alternate", "a-o1of2"): {"netvlad": 0.20, "sad": 0.60, "hog": 0.10},
          ("alternate", "a-o1of3"): {"sad": 0.60, "hog": 0.10}}               # no figure of netvlad
    rows = [{"protocol": p, "pair": pair, "adapter": a, "view": view, "recall_at_1": v if view == FULL else 1.0}
            for (p, pair), found in r1.items() for a, v in found.items() for view in (FULL, OFFSET40)]
    table = learned_against_handmade(pd.DataFrame(rows), learned=["netvlad"], handmade=["sad", "hog"],
                                     cases=list(r1))
    assert table[["protocol", "pair", "R@1", "best hand-made", "its R@1", "beats every hand-made",
                  "not beaten by it"]].values.tolist() == [
        ["seasons", "a-b", 0.80, "hog", 0.50, True, ""],
        ["seasons", "b-a", 0.50, "hog", 0.50, False, "hog"],
        ["alternate", "a-o1of2", 0.20, "sad", 0.60, False, "sad"],
    ]
    assert learned_summary(table, labels={"netvlad": "NetVLAD"}) == (
        "NetVLAD has a higher R@1 than every hand-made descriptor on 1 of 3 cases; it does not on seasons/b-a "
        "(0.500, not above hog); alternate/a-o1of2 (0.200, not above sad).")
