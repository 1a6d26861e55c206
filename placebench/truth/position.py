"""Ground truth by position: GPS logs interpolated to the frame times, true within a radius."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from placebench.errors import InputError
from placebench.truth import GroundTruthKind


class Position(GroundTruthKind):
    kind = "position"
    properties = {
        "radius_m": {"type": "number", "exclusiveMinimum": 0, "description": "the hard radius"},
        "soft_radius_m": {"type": "number", "exclusiveMinimum": 0,
                          "description": "the soft radius (at least radius_m; docs/metrics.md)"},
    }
    hard_key, soft_key = "radius_m", "soft_radius_m"
    positions = True
    gives_training_places = True

    def check(self, bench, *, source) -> None:
        if "radius_m" not in self.spec:
            raise InputError(source, "ground_truth of kind 'position' needs radius_m")
        no_gps = [name for name, spec in bench.traversals.items() if "gps" not in spec]
        if no_gps:
            raise InputError(source, f"position ground truth needs a gps log for traversal(s) {', '.join(no_gps)}")

    def pair_inputs(self, bench, case, *, data_dir, positions):
        return {"db_positions": positions(case.db_traversal), "query_positions": positions(case.query_traversal)}

    def pair_truth(self, bench, db, query, inputs):
        """With ground truth by position the database keeps only its frames that have a position: a
        match to a frame of unknown place could be neither right nor wrong, so no adapter is offered
        one (how many were left out is counted)."""
        from placebench.data.gps import local_xy
        from placebench.truth.softtruth import position_hard_soft

        db_positions, query_positions = inputs["db_positions"], inputs["query_positions"]
        db_pos = pd.read_parquet(db_positions)
        query_pos = pd.read_parquet(query_positions)
        for table, frame, path in ((db, db_pos, db_positions), (query, query_pos, query_positions)):
            if len(frame) != len(table):
                raise InputError(path, f"has {len(frame)} positions for {len(table)} frames")
        origin = first_valid(db_pos, source=db_positions)
        db_xy = np.column_stack(local_xy(db_pos["lat_deg"].to_numpy(), db_pos["lon_deg"].to_numpy(), origin_deg=origin))
        query_xy = np.column_stack(
            local_xy(query_pos["lat_deg"].to_numpy(), query_pos["lon_deg"].to_numpy(), origin_deg=origin))
        placed = np.flatnonzero(np.isfinite(db_xy).all(axis=1))
        truth = position_hard_soft(db_xy[placed], query_xy, radius_m=float(self.spec["radius_m"]),
                                   soft_radius_m=self.spec.get("soft_radius_m"))
        extra = {"db_without_position": int(len(db_xy) - len(placed))}
        hard, soft = (dataclasses.replace(t, counts={**t.counts, **extra}) for t in (truth.hard, truth.soft))
        return db.select(placed), hard, soft

    def describe(self) -> str:
        return (f"a database frame is a true match of a query frame when their GPS positions (interpolated to the "
                f"frame times, never across gaps longer than {self.spec['max_gap_s']:g} s) lie within "
                f"{self.spec['radius_m']:g} m")

    def describe_soft(self) -> str:
        return f"positions within {self.spec['soft_radius_m']:g} m"

    def loop_places(self, tables, positions):
        from placebench.data.gps import local_xy

        frame = pd.concat([pd.read_parquet(path) for path in positions], ignore_index=True)
        origin = first_valid(frame, source=positions[0])
        xy = np.column_stack(local_xy(frame["lat_deg"].to_numpy(), frame["lon_deg"].to_numpy(), origin_deg=origin))
        return xy, float(self.spec["radius_m"])


    def training_places(self, tables, positions):
        """Planar metres (east, north; NaN where GPS has a gap) of the training frames from their
        positions files, one per frame table and frame for frame; positives within ``radius_m``,
        negatives beyond NetVLAD's 25 m (or the radius, if larger)."""
        from placebench.adapters.places import NEGATIVE_BEYOND_M, TrainingPlaces
        from placebench.data.gps import local_xy

        if len(positions) != len(tables):
            raise ValueError(f"{len(positions)} positions files for {len(tables)} training frame tables")
        frames = []
        for table, path in zip(tables, positions):
            frame = pd.read_parquet(path)
            if len(frame) != len(table) or not np.array_equal(frame["frame_index"].to_numpy(), table.frame_index):
                raise InputError(path, f"holds the positions of {len(frame)} frames, not of the {len(table)} training "
                                       "frames of its frame table (other frame numbers)")
            frames.append(frame)
        frame = pd.concat(frames, ignore_index=True)
        origin = first_valid(frame, source=positions[0])
        xy = np.column_stack(local_xy(frame["lat_deg"].to_numpy(), frame["lon_deg"].to_numpy(), origin_deg=origin))
        radius = float(self.spec["radius_m"])
        return TrainingPlaces(xy, positive_within=radius, negative_beyond=max(NEGATIVE_BEYOND_M, radius), unit="m")


def first_valid(positions: pd.DataFrame, *, source) -> tuple[float, float]:
    valid = positions.dropna(subset=["lat_deg", "lon_deg"])
    if valid.empty:
        raise InputError(source, "no frame of the database traversal has a GPS position")
    return float(valid["lat_deg"].iloc[0]), float(valid["lon_deg"].iloc[0])
