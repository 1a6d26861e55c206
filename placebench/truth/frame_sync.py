"""Frame-synchronised recordings: the same frame index is the same place in every traversal."""

from __future__ import annotations

import numpy as np

from placebench.errors import InputError
from placebench.truth import GroundTruthKind


class FrameSync(GroundTruthKind):
    kind = "frame_sync"
    properties = {
        "tolerance_frames": {"type": "integer", "minimum": 0},
        "soft_tolerance_frames": {"type": "integer", "minimum": 0,
                                  "description": "the soft tolerance (at least tolerance_frames)"},
    }
    hard_key, soft_key = "tolerance_frames", "soft_tolerance_frames"
    gives_training_places = True

    def check(self, bench, *, source) -> None:
        if "tolerance_frames" not in self.spec:
            raise InputError(source, "ground_truth of kind 'frame_sync' needs tolerance_frames")

    def pair_truth(self, bench, db, query, inputs):
        from placebench.truth.softtruth import frame_sync_hard_soft

        _check_same_frames(db, query)
        truth = frame_sync_hard_soft(db.frame_index, query.frame_index,
                                     tolerance_frames=int(self.spec["tolerance_frames"]),
                                     soft_tolerance_frames=self.spec.get("soft_tolerance_frames"))
        return db, truth.hard, truth.soft

    def describe(self) -> str:
        return f"same frame index within ±{self.spec['tolerance_frames']} frames (frame-synchronised recordings)"

    def describe_soft(self) -> str:
        return f"same frame index within ±{self.spec['soft_tolerance_frames']} frames"

    def loop_places(self, tables, positions):
        index = np.concatenate([t.frame_index for t in tables]).astype(np.float64)
        return np.column_stack([index, np.zeros_like(index)]), float(self.spec["tolerance_frames"])

    def training_places(self, tables, positions):
        """The source frame numbers of the training frames (the same number is the same place in every
        traversal); positives within ``tolerance_frames``, negatives beyond 2.5 times it."""
        from placebench.adapters.places import NEGATIVE_RATIO, TrainingPlaces

        index = np.concatenate([t.frame_index for t in tables]).astype(np.float64)
        tolerance = float(self.spec["tolerance_frames"])
        return TrainingPlaces(index[:, None], positive_within=tolerance, negative_beyond=NEGATIVE_RATIO * tolerance,
                              unit="frames")


def _check_same_frames(db, query) -> None:
    """Frame-synchronised traversals must hold the same frame indices."""
    for table, other in ((query, db), (db, query)):
        missing = np.setdiff1d(other.frame_index, table.frame_index)
        if len(missing):
            first = ", ".join(str(int(i)) for i in missing[:5])
            raise InputError(
                table.recipe.get("source", "traversal"),
                f"lacks {len(missing)} frame indices that {other.recipe.get('source', 'its partner')} has "
                f"(first: {first})",
            )
