"""Season pairs: one traversal as the database, another as the query, the benchmark's ground truth between them."""

from __future__ import annotations

import itertools

from placebench.errors import InputError
from placebench.protocols import Protocol, read_pair_frames


class SeasonPairs(Protocol):
    kind = "season_pairs"
    properties = {
        "pairs": {"oneOf": [
            {"const": "all", "description": "every pairing of the traversals present, the earlier one as database"},
            {"type": "array", "minItems": 1,
             "items": {"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "string"}}},
        ]},
    }
    required = ("pairs",)
    rankable = True

    def pairs(self, bench) -> list[tuple[str, str]]:
        """(database, query) traversal pairs; ``all`` = every pairing."""
        if self.spec["pairs"] == "all":
            return list(itertools.combinations(bench.traversals, 2))
        return [(db, query) for db, query in self.spec["pairs"]]

    @staticmethod
    def pair_name(db: str, query: str) -> str:
        return f"{db}-{query}"

    def cases(self, bench) -> list:
        from placebench.protocols.benchmark import Case, rate_token

        rate = rate_token(bench.frames["fps"])
        return [Case(self.name, self.pair_name(db, query), self.kind, db, query, rate)
                for db, query in self.pairs(bench)]

    def check(self, bench, *, source) -> None:
        for db, query in self.pairs(bench):
            if db == query:
                raise InputError(source, f"protocol {self.name!r} pairs traversal {db!r} with itself: "
                                         "every query would find itself (R@1 = 1); pair two different traversals")

    def without(self, absent):
        if self.spec["pairs"] == "all":
            return self.spec
        pairs = [p for p in self.spec["pairs"] if not set(p) & set(absent)]
        return {**self.spec, "pairs": pairs} if pairs else None

    def inputs(self, bench, case, *, data_dir, frames, positions):
        return {**super().inputs(bench, case, data_dir=data_dir, frames=frames, positions=positions),
                **bench.truth.pair_inputs(bench, case, data_dir=data_dir, positions=positions)}

    def build(self, bench, case, inputs):
        from placebench.protocols.cases import CaseData

        db, query = read_pair_frames(inputs)
        db, truth, soft = bench.truth.pair_truth(bench, db, query, inputs)
        return CaseData(db, query, truth, soft)

    def describe(self, bench) -> str:
        pairs = ", ".join(f"{db} (database) → {q} (query)" for db, q in self.pairs(bench))
        return f"Season pairs: {pairs}. Ground truth: {bench.describe_ground_truth()}."
