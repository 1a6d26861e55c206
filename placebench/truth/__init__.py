"""Kinds of ground truth: how a season pair's true matches are found (``ground_truth.kind``).

One module per kind, each one :class:`GroundTruthKind` subclass; a separate package adds its own
under the ``placebench.truth`` entry-point group (:mod:`placebench.kinds`). A kind says which keys
of the definition it takes (a JSON schema), what it checks when the definition loads, which files
a case needs (:meth:`~GroundTruthKind.pair_inputs`), how it builds the hard and soft ground truth
of a pair (:meth:`~GroundTruthKind.pair_truth`) and how the report describes it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

from placebench.kinds import KindRegistry

#: Keys every kind of ground truth takes.
COMMON_PROPERTIES = {
    "kind": {"type": "string"},
    "max_gap_s": {"type": "number", "exclusiveMinimum": 0, "default": 3},
}


class GroundTruthKind:
    """One kind of ground truth, configured by the definition's ``ground_truth`` mapping ``spec``."""

    kind: ClassVar[str] = ""
    #: JSON schema of the keys this kind takes (besides ``kind`` and ``max_gap_s``).
    properties: ClassVar[dict[str, Any]] = {}
    required: ClassVar[tuple[str, ...]] = ()
    #: The key of the hard tolerance and of the soft one (None: no soft tolerance).
    hard_key: ClassVar[str | None] = None
    soft_key: ClassVar[str | None] = None
    #: True when a case needs each traversal's frame positions (``results/positions/...``).
    positions: ClassVar[bool] = False
    #: True when the kind says which frames of the training traversals show the same place
    #: (:meth:`training_places`), for an adapter whose fit learns from that.
    gives_training_places: ClassVar[bool] = False

    def __init__(self, spec: Mapping[str, Any]):
        self.spec = dict(spec)

    @classmethod
    def schema(cls) -> dict:
        return {"type": "object", "additionalProperties": False, "required": ["kind", *cls.required],
                "properties": {**COMMON_PROPERTIES, **cls.properties}}

    def with_defaults(self, traversals: dict[str, dict]) -> tuple[dict, dict[str, dict]]:
        """(ground truth spec, traversals) with this kind's defaults filled in."""
        return self.spec, traversals

    @property
    def has_soft(self) -> bool:
        """True when the ground truth has a soft set beside the hard one."""
        return self.soft_key is not None and self.soft_key in self.spec

    def check(self, bench, *, source: Path) -> None:
        """Raise :class:`~placebench.errors.InputError` naming ``source`` for what the kind cannot use."""

    def pair_inputs(self, bench, case, *, data_dir: Path, positions: Callable[[str], str]) -> dict[str, str]:
        """The files a season pair's ground truth is made from, by input name (``positions(t)`` is
        the positions file of traversal ``t`` at the case's rate)."""
        return {}

    def pair_truth(self, bench, db, query, inputs: Mapping[str, str | Path]):
        """(database table, hard ground truth, soft ground truth) of a season pair; the database
        may lose frames whose place is unknown."""
        raise NotImplementedError

    def describe(self) -> str:
        """The report's sentence on what a true match is."""
        raise NotImplementedError

    def describe_soft(self) -> str:
        return f"within {self.spec[self.soft_key]:g} ({self.soft_key})"

    def loop_places(self, tables, positions):
        """(xy (n, 2), radius) of a loop-closure sequence's frames, or None (no place ground truth)."""
        return None

    def training_places(self, tables, positions):
        """The :class:`~placebench.adapters.places.TrainingPlaces` of the frames of the training frame
        ``tables`` (in order; ``positions``: their positions files, for a kind by position), or None
        where the kind cannot say (:attr:`gives_training_places`)."""
        return None


REGISTRY = KindRegistry(base=GroundTruthKind, package="placebench.truth", group="placebench.truth",
                        what="ground truth")


def truth_of(spec: Mapping[str, Any]) -> GroundTruthKind:
    """The ground-truth object of a definition's ``ground_truth`` mapping."""
    return REGISTRY.get(spec["kind"])(spec)
