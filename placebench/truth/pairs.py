"""Ground truth from a file of true pairs: CSV, the Corridor dataset's array, VPR-Bench, the VPR tutorial."""

from __future__ import annotations

from placebench.errors import InputError
from placebench.truth import GroundTruthKind

#: Ground-truth file formats that store a soft set.
SOFT_FORMATS = ("vpr-tutorial",)


class PairsFile(GroundTruthKind):
    kind = "pairs"
    properties = {
        "file": {"type": "string", "description": "ground-truth file, relative to the dataset folder"},
        "format": {"enum": ["csv", "corridor-npy", "vpr-bench", "vpr-tutorial"],
                   "description": "csv (query_index,db_index rows), the Corridor dataset's pickled array, "
                                  "VPR-Bench's ground_truth_new.npy or the VPR tutorial's GT.npz"},
        "out_of_range": {"enum": ["refuse", "clip"],
                         "description": "vpr-bench: a reference index outside the database is refused "
                                        "(default) or dropped with a counted warning"},
    }

    @property
    def has_soft(self) -> bool:
        return self.spec.get("format") in SOFT_FORMATS

    def check(self, bench, *, source) -> None:
        if "file" not in self.spec:
            raise InputError(source, "ground_truth of kind 'pairs' needs file")

    def pair_inputs(self, bench, case, *, data_dir, positions):
        return {"gt_file": str(data_dir / self.spec["file"])}

    def pair_truth(self, bench, db, query, inputs):
        """(hard, soft) from the file; soft from the files that store it (the VPR tutorial's GTsoft)."""
        gt_file, n_db, n_query = inputs["gt_file"], len(db), len(query)
        if self.spec.get("format") == "vpr-tutorial":
            from placebench.data.readers.tutorial import read_tutorial_npz

            truth = read_tutorial_npz(gt_file, n_db=n_db, n_query=n_query)
            return db, truth.hard, truth.soft
        from placebench.truth.gtfiles import read_pairs_file

        hard = read_pairs_file(gt_file, fmt=self.spec.get("format", "csv"), n_db=n_db, n_query=n_query,
                               out_of_range=self.spec.get("out_of_range", "refuse"))
        return db, hard, hard

    def describe(self) -> str:
        return f"the true pairs listed in {self.spec['file']} (converted from format {self.spec.get('format', 'csv')})"

    def describe_soft(self) -> str:
        return f"the soft set of {self.spec['file']} (GTsoft)"
