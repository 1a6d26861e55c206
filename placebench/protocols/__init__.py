"""Evaluation protocols: how a benchmark's traversals become cases (``protocols.<name>.kind``).

One module per protocol kind, each one :class:`Protocol` subclass; a separate package adds its own
under the ``placebench.protocols`` entry-point group (:mod:`placebench.kinds`). A protocol says
which keys of the definition it takes (a JSON schema), which cases it makes and how each is named
(:meth:`~Protocol.cases`), which files a case needs (:meth:`~Protocol.inputs`), how a case's
database, query and ground truth are built from them (:meth:`~Protocol.build`), and how the report
describes it (:meth:`~Protocol.describe`, :meth:`~Protocol.report_table`).

Every protocol takes ``view_sets`` (the view sets its cases are matched on; default: every set of
the benchmark) and ``ranked`` (whether it ranks the leaderboard, for a kind that can).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

from placebench.kinds import KindRegistry

#: Keys every protocol takes.
COMMON_PROPERTIES = {
    "kind": {"type": "string"},
    "ranked": {"type": "boolean"},
    "view_sets": {"type": "array", "minItems": 1, "items": {"type": "string"},
                  "description": "the view sets its cases are matched on (default: every set of the benchmark)"},
}


class Protocol:
    """One protocol of a benchmark: its name and its definition mapping ``spec``."""

    kind: ClassVar[str] = ""
    #: JSON schema of the keys this kind takes (besides those of :data:`COMMON_PROPERTIES`).
    properties: ClassVar[dict[str, Any]] = {}
    required: ClassVar[tuple[str, ...]] = ()
    #: Extra JSON-schema keywords of the spec (``oneOf`` and the like).
    constraints: ClassVar[dict[str, Any]] = {}
    #: True when the protocol's cases can rank the leaderboard (pairs of two traversals).
    rankable: ClassVar[bool] = False

    def __init__(self, name: str, spec: Mapping[str, Any]):
        self.name = name
        self.spec = dict(spec)

    @classmethod
    def schema(cls) -> dict:
        return {"type": "object", "additionalProperties": False, "required": ["kind", *cls.required],
                "properties": {**COMMON_PROPERTIES, **cls.properties}, **cls.constraints}

    def cases(self, bench) -> list:
        """The protocol's :class:`~placebench.protocols.benchmark.Case` objects, in order; each names its pair."""
        raise NotImplementedError

    def check(self, bench, *, source: Path) -> None:
        """Raise :class:`~placebench.errors.InputError` naming ``source`` for what it cannot use."""

    def without(self, absent: set[str]) -> dict | None:
        """The spec without the traversals in ``absent``; None when no case is left."""
        return self.spec

    def inputs(self, bench, case, *, data_dir: Path, frames: Callable[[str], str],
               positions: Callable[[str], str]) -> dict[str, str]:
        """The files a case is built from, by input name: ``db_frames`` and ``query_frames``
        (``frames(t)``: traversal ``t``'s frame table at the case's rate) and whatever else it needs."""
        return {"db_frames": frames(case.db_traversal), "query_frames": frames(case.query_traversal)}

    def frames_seen(self, bench, case):
        """The frames of the case's traversals it uses, as a
        :class:`~placebench.adapters.features.FrameSelection`, or None for every frame (the default):
        a traversal is described only over the frames its cases use."""
        return None

    def build(self, bench, case, inputs: Mapping[str, str | Path]):
        """The case's :class:`~placebench.protocols.cases.CaseData` from the files of :meth:`inputs`."""
        raise NotImplementedError

    def describe(self, bench) -> str:
        """The report's description of the protocol."""
        raise NotImplementedError

    def report_table(self, bench, metrics, *, intervals, interval_note: str):
        """(heading, text, table, percent) of the protocol's own report section; ``table`` is also
        written as ``<protocol>.parquet`` when ``percent`` is True (a table of its own figures)."""
        from placebench.protocols.views import FULL
        from placebench.reporting.report import MAIN_METRICS, METRIC_LABELS

        rows = metrics[(metrics["protocol"] == self.name) & (metrics["view"] == FULL)]
        columns = [c for c in ("pair", "label", *MAIN_METRICS, "extended_precision") if c in rows.columns]
        table = rows[columns].rename(columns={"label": "adapter", **METRIC_LABELS})
        return f"Protocol {self.name}: every pair", self.describe(bench), table, False


REGISTRY = KindRegistry(base=Protocol, package="placebench.protocols", group="placebench.protocols",
                        what="protocol")


def protocol_of(name: str, spec: Mapping[str, Any]) -> Protocol:
    """The protocol object of a definition's ``protocols.<name>`` mapping."""
    return REGISTRY.get(spec["kind"])(name, spec)


def read_pair_frames(inputs: Mapping[str, str | Path]):
    """The database and query frame tables of a case's inputs, refusing an empty traversal."""
    from placebench.data.frametable import read_frame_table
    from placebench.errors import InputError

    tables = []
    for key in ("db_frames", "query_frames"):
        table = read_frame_table(inputs[key])
        if len(table) == 0:
            raise InputError(inputs[key], "traversal has no frames")
        tables.append(table)
    return tables
