"""netvlad-triplet and the places a fit learns from: the triplet ranking loss and the selection of
positives and negatives against hand computations, the fine-tuning lowering the training loss,
determinism, the fit job's record of what supervised it, and definitions whose ground truth gives
no places refused. The contract kit's fit check runs on it in tests/test_adapter_contract.py."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from placebench.adapters.fit import fit_adapter
from placebench.adapters.places import TrainingPlaces
from placebench.adapters.testing import synthetic_route
from placebench.adapters.validation import AdapterError
from placebench.data.frametable import FrameTable, write_frame_table
from placebench.errors import InputError
from placebench.protocols.benchmark import load_benchmark
from placebench.truth.frame_sync import FrameSync
from placebench.truth.position import Position

torch = pytest.importorskip("torch")

from placebench.algorithms.netvlad import NetVLAD, NetVLADTriplet, triplet_ranking_loss  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def _table(frame_index, *, images=None) -> FrameTable:
    n = len(frame_index)
    images = np.zeros((n, 8, 8), np.uint8) if images is None else images
    return FrameTable(images, np.asarray(frame_index, np.int64), np.arange(n, dtype=float),
                      np.array(["x"] * n, dtype=object))


def test_the_triplet_ranking_loss_is_the_hand_computation():
    # q = (1, 0); positives (0.6, 0.8) and (0.8, 0.6) at squared distances 0.8 and 0.4: the best is 0.4.
    # Negatives (0, 1), (0.6, -0.8), (0.8, -0.6), (1, 0) at squared distances 2, 0.8, 0.4 and 0; with
    # m = 0.1: max(0, 0.5 - 2) + max(0, 0.5 - 0.8) + max(0, 0.5 - 0.4) + max(0, 0.5 - 0) = 0.1 + 0.5.
    query = torch.tensor([1.0, 0.0], dtype=torch.float64)
    positives = torch.tensor([[0.6, 0.8], [0.8, 0.6]], dtype=torch.float64)
    negatives = torch.tensor([[0.0, 1.0], [0.6, -0.8], [0.8, -0.6], [1.0, 0.0]], dtype=torch.float64)
    assert float(triplet_ranking_loss(query, positives, negatives, margin=0.1)) == pytest.approx(0.6, abs=1e-12)
    # the margin alone separates: no negative nearer than the best positive plus m, no loss
    assert float(triplet_ranking_loss(query, positives[1:], negatives[:2], margin=0.1)) == 0.0


def test_positives_and_negatives_from_places_by_hand():
    # places 0, 1, 2, 5, 9 and one unknown; positives within 1 (not the frame itself), negatives beyond 3
    places = TrainingPlaces(np.array([[0.0], [1.0], [2.0], [5.0], [9.0], [np.nan]]), positive_within=1,
                            negative_beyond=3, unit="frames")
    queries, positives, negatives = places.triplets()
    # frame 0: positive 1, negatives 3 (5) and 4 (9); frame 1: positives 0 and 2, negatives 3 (4 away) and 4;
    # frame 2: positive 1, negative 4 only (frame 3 is 3 away: not beyond 3); frames 3 and 4 have no
    # positive, frame 5 no place
    assert queries.tolist() == [0, 1, 2]
    assert [p.tolist() for p in positives] == [[1], [0, 2], [1]]
    assert [n.tolist() for n in negatives] == [[3, 4], [3, 4], [4]]
    assert places.provenance() == {"unit": "frames", "positive_within": 1.0, "negative_beyond": 3.0,
                                   "n_frames": 6, "n_placed": 5, "triplets": 3}
    with pytest.raises(ValueError, match="positive_within <= negative_beyond"):
        TrainingPlaces(np.zeros((2, 1)), positive_within=3, negative_beyond=1, unit="m")


def test_frame_synchronised_places_are_the_source_frame_numbers_of_every_training_table():
    # two traversals, frames 0, 1, 2, 3, 10 and 0, 5 (rows 0-4 and 5-6); tolerance 2: negatives beyond 5
    places = FrameSync({"kind": "frame_sync", "tolerance_frames": 2}).training_places(
        [_table([0, 1, 2, 3, 10]), _table([0, 5])], [])
    assert (places.positive_within, places.negative_beyond, places.unit) == (2.0, 5.0, "frames")
    queries, positives, negatives = places.triplets()
    # row 4 (frame 10) has no frame within 2; row 6 (frame 5) has row 3 (frame 3) within 2 but no frame
    # beyond 5 (frames 0 and 10 are 5 away)
    assert queries.tolist() == [0, 1, 2, 3, 5]
    assert [p.tolist() for p in positives] == [[1, 2, 5], [0, 2, 3, 5], [0, 1, 3, 5], [1, 2, 6], [0, 1, 2]]
    assert [n.tolist() for n in negatives] == [[4]] * 5


def test_places_by_position_are_planar_metres_with_netvlad_s_25_m_for_negatives(tmp_path):
    # frames 0, 8, 30 and 60 m north of the first along a meridian (1 degree of latitude at 59 N is
    # 111.4 km), and one without a position; radius 15 m
    north = np.array([0.0, 8.0, 30.0, 60.0, np.nan])
    positions = pd.DataFrame({"frame_index": np.arange(5) * 12, "timestamp_s": np.arange(5.0),
                              "lat_deg": 59.0 + north / 111_400.0, "lon_deg": np.full(5, 10.0)})
    path = tmp_path / "training.parquet"
    positions.to_parquet(path)
    truth = Position({"kind": "position", "radius_m": 15, "max_gap_s": 3})
    places = truth.training_places([_table(np.arange(5) * 12)], [str(path)])
    assert (places.positive_within, places.negative_beyond, places.unit) == (15.0, 25.0, "m")
    np.testing.assert_allclose(places.coordinates[:4], np.column_stack([np.zeros(4), north[:4]]), atol=0.2)
    assert np.isnan(places.coordinates[4]).all()
    queries, positives, negatives = places.triplets()
    # 0 m: positive 8 m, negatives 30 and 60 m; 8 m: positive 0 m, negative 60 m only (30 m is 22 m away)
    assert queries.tolist() == [0, 1]
    assert [p.tolist() for p in positives] == [[1], [0]] and [n.tolist() for n in negatives] == [[2, 3], [3]]
    with pytest.raises(InputError, match=re.escape(f"{path}: holds the positions of 5 frames, not of the 5 training")):
        truth.training_places([_table(np.arange(5))], [str(path)])


def _two_conditions(n: int = 20) -> tuple[np.ndarray, TrainingPlaces]:
    """A colour route and its negative (another condition of the same places): frame i of each shows
    place i, the same place in the other condition its only positive, frames beyond 2 negatives."""
    route = synthetic_route(n, height=64, width=96, seed=3, colour=True)
    images = np.concatenate([route, 255 - route])
    places = TrainingPlaces(np.concatenate([np.arange(n), np.arange(n)]).astype(float)[:, None],
                            positive_within=0, negative_beyond=2, unit="frames")
    return images, places


def _training_loss(vectors: np.ndarray, places: TrainingPlaces, *, margin: float, negatives: int) -> float:
    """The mean over queries of sum_j max(0, min_i |q - p_i|^2 + m - |q - n_j|^2) over the query's
    ``negatives`` nearest negatives, computed here in float64 from the definition."""
    coordinates = places.coordinates[:, 0]
    losses = []
    for q in range(len(vectors)):
        gap = np.abs(coordinates - coordinates[q])
        positive = np.flatnonzero((gap <= places.positive_within) & (np.arange(len(vectors)) != q))
        negative = np.flatnonzero(gap > places.negative_beyond)
        if len(positive) and len(negative):
            best = min(float(np.sum((vectors[p] - vectors[q]) ** 2)) for p in positive)
            nearest = sorted(float(np.sum((vectors[n] - vectors[q]) ** 2)) for n in negative)[:negatives]
            losses.append(sum(max(0.0, best + margin - d) for d in nearest))
    return float(np.mean(losses))


def test_fine_tuning_lowers_the_training_triplet_loss_from_netvlad_s_own_initialisation():
    images, places = _two_conditions()
    untuned = NetVLADTriplet(clusters=8, dimensions=None, epochs=0)
    untuned.fit(images, places=places)
    plain = NetVLAD(clusters=8, dimensions=None)
    plain.fit(images)
    # before fine-tuning, the layer is netvlad's k-means one: w = 2 alpha c, b = -alpha |c|^2
    model, reference = untuned.fitted_model(), plain.fitted_model()
    assert np.array_equal(model["centroids"], reference["centroids"])
    alpha = reference["alpha"][0]
    assert np.array_equal(model["assign_weight"], (2 * alpha * reference["centroids"]).astype(np.float32))
    assert np.array_equal(untuned.describe(images), plain.describe(images))

    tuned = NetVLADTriplet(clusters=8, dimensions=None)
    tuned.fit(images, places=places)
    before = _training_loss(untuned.describe(images).astype(np.float64), places, margin=0.1, negatives=10)
    after = _training_loss(tuned.describe(images).astype(np.float64), places, margin=0.1, negatives=10)
    assert before > 0 and after < before, (before, after)
    assert not np.array_equal(tuned.fitted_model()["assign_bias"], model["assign_bias"])


@pytest.mark.parametrize("threads", [1, 2])
def test_two_fits_give_byte_identical_models(threads):
    images, places = _two_conditions(12)
    models = []
    for _ in range(2):
        adapter = NetVLADTriplet(clusters=8, dimensions=16, threads=threads)
        adapter.fit(images.copy(), places=places)
        models.append(adapter.fitted_model())
    assert sorted(models[0]) == ["assign_bias", "assign_weight", "centroids", "pca_components", "pca_mean",
                                 "pca_scales"]
    assert all(models[0][k].tobytes() == models[1][k].tobytes() for k in models[0])


def test_the_fit_refuses_without_places_or_without_any_triplet():
    images, places = _two_conditions(6)
    with pytest.raises(ValueError, match="learns which training frames show the same place"):
        NetVLADTriplet(clusters=4).fit(images)
    apart = TrainingPlaces(np.arange(12.0)[:, None] * 10, positive_within=1, negative_beyond=2, unit="frames")
    with pytest.raises(ValueError, match="no training frame has both a potential positive"):
        NetVLADTriplet(clusters=4).fit(images, places=apart)
    with pytest.raises(ValueError, match="places of 6 frames for 12 training images"):
        NetVLADTriplet(clusters=4).fit(images, places=TrainingPlaces(np.zeros((6, 1)), positive_within=0,
                                                                      negative_beyond=0, unit="frames"))


def _definition(tmp_path: Path, name: str, adapters: list[str]) -> Path:
    raw = yaml.safe_load((REPO / "benchmarks" / f"{name}.yaml").read_text())
    path = tmp_path / f"{name}.yaml"
    raw = {key: value for key, value in raw.items() if key not in ("examples", "loop_closure")}
    path.write_text(yaml.safe_dump({**raw, "adapters": adapters}))
    return path


def test_a_definition_whose_ground_truth_gives_no_places_is_refused_for_a_places_needing_adapter(tmp_path):
    corridor = _definition(tmp_path, "corridor", ["sad", "netvlad-triplet"])
    with pytest.raises(InputError, match=re.escape(
            f"{corridor}: adapter(s) netvlad-triplet learn which training frames show the same place from the "
            "ground truth, and ground truth of kind 'pairs' gives no places for the training traversal(s) ref")):
        load_benchmark(corridor)
    # training from another dataset: the definition does not give that dataset's ground truth
    gopro = _definition(tmp_path, "gopro-clip", ["sad", "netvlad-triplet"])
    with pytest.raises(InputError, match=re.escape(f"{gopro}: adapter(s) netvlad-triplet learn") +
                       ".*come from dataset 'embedded', whose ground truth the definition does not give"):
        load_benchmark(gopro)
    # netvlad learns from images alone: the same definitions load
    for name in ("corridor", "gopro-clip"):
        assert load_benchmark(_definition(tmp_path, name, ["sad", "netvlad"])).adapters == ("sad", "netvlad")


def test_the_fit_job_gives_the_frame_numbers_and_records_what_supervised_the_fit(tmp_path):
    # frames 0..9 and 30 of day_left; Gardens Point's tolerance of 2 frames: negatives beyond 5; frames 0..9
    # each have a neighbour within 2 and a frame beyond 5, frame 30 has no positive: 10 triplets
    frames = [*range(10), 30]
    training = tmp_path / "day_left.parquet"
    write_frame_table(_table(frames, images=synthetic_route(11, height=64, width=96, seed=2, colour=True)), training)
    definition = _definition(tmp_path, "gardens-point", ["sad", "netvlad-triplet"])
    fit_adapter("netvlad-triplet", [training], out=tmp_path / "model", places_from=definition)
    record = json.loads((tmp_path / "model" / "model.json").read_text())
    assert record["places"] == {
        "definition": str(definition), "ground_truth": {"kind": "frame_sync", "tolerance_frames": 2, "max_gap_s": 3},
        "from": "frame numbers", "unit": "frames", "positive_within": 2.0, "negative_beyond": 5.0,
        "n_frames": 11, "n_placed": 11, "triplets": 10}
    assert sorted(record["arrays"]) == ["assign_bias", "assign_weight", "centroids", "pca_components", "pca_mean",
                                        "pca_scales"]
    with pytest.raises(AdapterError, match="give the benchmark definition whose ground truth says so"):
        fit_adapter("netvlad-triplet", [training], out=tmp_path / "no-places")
    with pytest.raises(AdapterError, match="is not by position; its places are the frame numbers"):
        fit_adapter("netvlad-triplet", [training], out=tmp_path / "positions", places_from=definition,
                    positions=[training])
    with pytest.raises(AdapterError, match="learns from its training images alone"):
        fit_adapter("netvlad", [training], out=tmp_path / "netvlad", places_from=definition)
    assert not (tmp_path / "no-places").exists() and not (tmp_path / "positions").exists()
