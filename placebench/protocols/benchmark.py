"""Benchmark definitions: YAML files in ``benchmarks/`` naming traversals, ground truth, protocols,
views and adapters. Loading validates the file against ``schemas/benchmark.schema.yaml`` and the
schema of each protocol and ground-truth kind (:mod:`placebench.protocols`,
:mod:`placebench.truth`), checks every view against the frame width (:mod:`placebench.protocols.views`) and
every cross-reference (traversals named by protocols, adapters known to the registry).

A *case* is one evaluation unit: a protocol applied to one database/query pair, named
``{protocol}/{pair}`` (:attr:`Case.name`); each protocol names its pairs (season pairs
``{db}-{query}``, alternate-frame splits ``{traversal}-o{num}of{den}``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from placebench.adapters import DescriptorAdapter, NearestSearch
from placebench.adapters.registry import UnknownAdapterError, make_adapter, output_name
from placebench.errors import InputError
from placebench.kinds import UnknownKindError
from placebench.protocols.views import (
    DEFAULT_VIEW_SETS, DEFAULT_VIEWS, FULL, VIEWPOINT, View, ViewSpec, misfit, parse_views, views_of_sets,
)


def _schema() -> dict:
    text = resources.files("placebench").joinpath("schemas/benchmark.schema.yaml").read_text()
    return yaml.safe_load(text)


@dataclass(frozen=True)
class Case:
    """One evaluation unit of a benchmark."""

    protocol: str
    pair: str
    kind: str
    db_traversal: str
    query_traversal: str
    rate: str
    """Frame rate of the frames used, as a file-name token: ``1fps``, ``12fps``..."""
    offset: Fraction | None = None
    step_s: float | None = None
    tolerance_frames: int | None = None
    step_frames: int | None = None

    @property
    def name(self) -> str:
        """``{protocol}/{pair}``, the case's name in paths and messages."""
        return f"{self.protocol}/{self.pair}"


@dataclass(frozen=True)
class Benchmark:
    name: str
    title: str
    description: str
    dataset: str
    traversals: dict[str, dict[str, Any]]
    frames: dict[str, Any]
    ground_truth: dict[str, Any]
    protocols: dict[str, dict[str, Any]]
    adapters: tuple[str, ...]
    source: Path
    experiments: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    loop_closure: dict[str, Any] | None = None
    examples: dict[str, Any] | None = None
    route_map: dict[str, Any] | None = None
    statistics: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Settings of the bootstrap intervals and paired tests (:class:`placebench.evaluation.stats.BootstrapSettings`)."""
    training: dict[str, Any] | None = None
    """The training data of the adapters that declare a fit stage: ``name``, ``traversals``, ``rate``."""
    views: dict[str, ViewSpec] = dataclasses.field(default_factory=lambda: dict(DEFAULT_VIEWS))
    """Every view the definition knows by name: the defaults and its own (:mod:`placebench.protocols.views`)."""
    view_sets: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=lambda: dict(DEFAULT_VIEW_SETS))
    """Named groups of views; :data:`~placebench.protocols.views.VIEWPOINT` is the viewpoint test."""
    tables: dict[str, Any] = dataclasses.field(default_factory=dict)
    """The report's paper-layout tables' settings (``table2.methods``: :mod:`placebench.reporting.paper`)."""

    @property
    def truth(self):
        """The ground truth's kind object (:mod:`placebench.truth`)."""
        from placebench.truth import truth_of

        return truth_of(self.ground_truth)

    def traversal_source(self, name: str) -> tuple[dict, str]:
        """(spec, dataset key) of traversal ``name``: one of the benchmark's, or a training traversal
        of another dataset (``training.sources``); KeyError for neither."""
        if name in self.traversals:
            return self.traversals[name], self.dataset
        if self.training and self.training["dataset"] and name in self.training["sources"]:
            return self.training["sources"][name], self.training["dataset"]
        raise KeyError(name)

    def protocol(self, name: str):
        """The protocol object called ``name`` (:mod:`placebench.protocols`)."""
        from placebench.protocols import protocol_of

        return protocol_of(name, self.protocols[name])

    @property
    def has_soft_truth(self) -> bool:
        """True when the ground truth has a soft set beside the hard one: a soft tolerance
        (``soft_tolerance_frames``, ``soft_radius_m``) or a file that stores one (``vpr-tutorial``)."""
        return self.truth.has_soft

    def describe_ground_truth(self) -> str:
        """The report's sentence on what a true match is, and on the soft set where there is one."""
        truth = self.truth
        text = truth.describe()
        if truth.has_soft:
            text += (f"; soft ground truth: {truth.describe_soft()} — a match in the soft set but not the hard one "
                     "is neither correct nor a false positive: it is left out of precision and match accuracy, and "
                     "recall is unchanged (docs/metrics.md)")
        return text

    def view_names(self, protocol: str | None = None) -> tuple[str, ...]:
        """The views a protocol's cases are matched on, in order: ``full``, then the views of its
        view sets (every set of the benchmark where it names none); without ``protocol``, those of
        every protocol."""
        names = [protocol] if protocol is not None else list(self.protocols)
        found = [FULL]
        for name in names:
            sets = self.protocols[name].get("view_sets", list(self.view_sets))
            found += views_of_sets(self.view_sets, sets)
        return tuple(dict.fromkeys(found))

    def view(self, name: str) -> View:
        """The view called ``name`` at the benchmark's frame width."""
        return self.views[name].at(int(self.frames["width"]))

    def views_of(self, protocol: str | None = None) -> tuple[View, ...]:
        """:meth:`view_names` as :class:`~placebench.protocols.views.View` objects at the frame width."""
        return tuple(self.view(name) for name in self.view_names(protocol))

    def crop_series(self) -> tuple[View, ...]:
        """The viewpoint test's crop-shift views (both windows of one width), in set order."""
        return tuple(v for v in map(self.view, self.view_sets.get(VIEWPOINT, ())) if v.is_crop_shift)

    def offset_view(self) -> View | None:
        """The viewpoint test's offset view (Lowry and Andreasson's protocol), if it has one."""
        return next((v for v in map(self.view, self.view_sets.get(VIEWPOINT, ())) if v.offset), None)

    @property
    def adapter_outputs(self) -> tuple[str, ...]:
        """Stable output names of the adapters, in definition order."""
        return tuple(output_name(spec) for spec in self.adapters)

    def cases(self) -> list[Case]:
        """Every case of every protocol, in definition order."""
        return [case for name in self.protocols for case in self.protocol(name).cases(self)]

    def season_pairs(self, protocol: str) -> list[tuple[str, str]]:
        """(database, query) traversal pairs of a season-pair protocol; ``all`` = every pairing."""
        return self.protocol(protocol).pairs(self)

    def case(self, protocol: str, pair: str) -> Case:
        for candidate in self.cases():
            if candidate.protocol == protocol and candidate.pair == pair:
                return candidate
        raise KeyError(f"benchmark {self.name!r} has no case {protocol}/{pair}")

    def ranked_protocol(self) -> str:
        """The protocol whose full-view results rank the leaderboard: the first protocol of a rankable
        kind (season pairs) marked ``ranked`` (default: the first of a rankable kind, else the first protocol)."""
        season = [name for name in self.protocols if self.protocol(name).rankable]
        marked = [name for name in season if self.protocols[name].get("ranked")]
        return (marked or season or list(self.protocols))[0]

    def loop_sequences(self) -> dict[str, list[str]]:
        """Loop-closure sequences by name (``summer+winter``), only those whose traversals are all present."""
        if not self.loop_closure:
            return {}
        return {"+".join(seq): list(seq) for seq in self.loop_closure["sequences"]
                if all(t in self.traversals for t in seq)}

    def frame_rates(self, traversal: str) -> list[str]:
        """File-name rate tokens at which ``traversal``'s frames are needed."""
        rates = {case.rate for case in self.cases() if traversal in (case.db_traversal, case.query_traversal)}
        return sorted(rates)

    def sample_rate(self, traversal: str) -> str | None:
        """The rate token of the frames that show what ``traversal`` looks like: the benchmark's
        own rate where its cases use it, else the first rate they use (a traversal split at its
        native rate); None when no case uses the traversal."""
        rates = self.frame_rates(traversal)
        own = rate_token(self.frames["fps"])
        return own if own in rates else (rates[0] if rates else None)


def present_traversals(bench: Benchmark, data_dir: str | Path) -> tuple[Benchmark, list[str]]:
    """``bench`` without its optional traversals whose data is absent under ``data_dir``.

    Returns the restricted benchmark and the names of the traversals left out. Explicit pairs that
    name a left-out traversal are dropped, and protocols left without a case are dropped too.
    """
    data_dir = Path(data_dir)
    absent = [
        name for name, spec in bench.traversals.items()
        if spec.get("optional") and not (data_dir / (spec.get("video") or spec["images"])).exists()
    ]
    if not absent:
        return bench, []
    traversals = {name: spec for name, spec in bench.traversals.items() if name not in absent}
    protocols = {}
    for name in bench.protocols:
        spec = bench.protocol(name).without(set(absent))
        if spec is not None:
            protocols[name] = spec
    present = dataclasses.replace(bench, traversals=traversals, protocols=protocols)
    _check_training(present, optional_cases=True)
    return present, absent


#: The rate token (and ``fps`` value) of every source frame, at the video's own rate.
NATIVE = "native"


def rate_token(fps: float | str) -> str:
    """``1`` -> ``1fps``, ``12.5`` -> ``12.5fps``, ``native`` -> ``native``."""
    if fps == NATIVE:
        return NATIVE
    value = float(fps)
    return f"{int(value)}fps" if value.is_integer() else f"{value:g}fps"


def fps_of(rate: str) -> float | None:
    """Inverse of :func:`rate_token`; None for the native rate (every frame)."""
    if rate == NATIVE:
        return None
    return float(rate.removesuffix("fps"))


def load_benchmark(path: str | Path) -> Benchmark:
    """Read and validate a benchmark definition.

    Raises
    ------
    InputError
        naming the file, for a schema violation, an unknown traversal or an unknown adapter.
    """
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise InputError(path, "benchmark definition not found") from exc
    except yaml.YAMLError as exc:
        raise InputError(path, f"not valid YAML ({exc})") from exc
    try:
        jsonschema.validate(raw, _schema())
    except jsonschema.ValidationError as exc:
        where = "/".join(str(p) for p in exc.absolute_path) or "(top level)"
        raise InputError(path, f"invalid benchmark definition at {where}: {exc.message}") from exc
    frames = {"fps": 1, "width": 64, "height": 32, **raw.get("frames", {})}
    truth_class = _kind_class(path, "ground_truth", raw["ground_truth"], "truth")
    _check_soft_tolerance(path, raw["ground_truth"])
    _validate_part(path, raw["ground_truth"], truth_class.schema(), "ground_truth")
    for name, spec in raw["protocols"].items():
        _validate_part(path, spec, _kind_class(path, f"protocols/{name}", spec, "protocols").schema(),
                       f"protocols/{name}")
    ground_truth, traversals = truth_class({"max_gap_s": 3, **raw["ground_truth"]}).with_defaults(raw["traversals"])
    bench = Benchmark(
        name=raw["name"],
        title=raw["title"],
        description=raw.get("description", ""),
        dataset=raw["dataset"],
        traversals=traversals,
        frames=frames,
        ground_truth=ground_truth,
        protocols=raw["protocols"],
        adapters=tuple(raw["adapters"]),
        source=path,
        experiments=raw.get("experiments", {}),
        loop_closure=({"exclusion_frames": 30, **raw["loop_closure"]} if "loop_closure" in raw else None),
        route_map=raw.get("route_map"),
        examples=({"queries": 4, **raw["examples"]} if "examples" in raw else None),
        statistics=raw.get("statistics", {}),
        training=_training(raw.get("training"), fps=frames["fps"]),
        views=parse_views(raw.get("views")),
        view_sets={**DEFAULT_VIEW_SETS, **{name: tuple(views) for name, views in raw.get("view_sets", {}).items()}},
        tables=raw.get("tables", {}),
    )
    _check_references(bench)
    _check_training(bench)
    return bench


def _training(spec: dict | None, *, fps) -> dict | None:
    if spec is None:
        return None
    return {"name": spec.get("name", "+".join(spec["traversals"])), "traversals": list(spec["traversals"]),
            "rate": rate_token(spec.get("fps", fps)), "dataset": spec.get("dataset"),
            "sources": dict(spec.get("sources", {}))}


def _check_training(bench: Benchmark, *, optional_cases: bool = False) -> None:
    """Training traversals exist and are never a traversal a case queries, nor one of a loop-closure
    sequence that a fitted adapter closes loops on; an adapter that fits has training data. Cases
    of optional traversals are checked with ``optional_cases`` only: when the traversals present
    are known (:func:`present_traversals`)."""
    from placebench.adapters.registry import inner_spec

    path, training = bench.source, bench.training
    looping = [spec for spec in (bench.loop_closure or {}).get("adapters", ())
               if getattr(make_adapter(inner_spec(spec) or spec), "fits", False)]
    fitting = [spec for spec in bench.adapters if getattr(make_adapter(inner_spec(spec) or spec), "fits", False)]
    fitting += [spec for spec in looping if spec not in fitting]
    if fitting and training is None:
        raise InputError(path, f"adapter(s) {', '.join(fitting)} must be fitted before they describe, and the "
                               "definition names no training data (training: {traversals: [...]})")
    if training is None:
        return
    placing = [spec for spec in fitting if getattr(make_adapter(inner_spec(spec) or spec), "fit_needs_places", False)]
    if placing and not bench.truth.gives_training_places:
        raise InputError(path, f"adapter(s) {', '.join(placing)} learn which training frames show the same place "
                               f"from the ground truth, and ground truth of kind {bench.ground_truth['kind']!r} "
                               f"gives no places for the training traversal(s) {', '.join(training['traversals'])}")
    if training["dataset"] is not None and training["dataset"] != bench.dataset:
        if placing:
            raise InputError(path, f"adapter(s) {', '.join(placing)} learn which training frames show the same "
                                   f"place from the ground truth, and the training traversals come from dataset "
                                   f"{training['dataset']!r}, whose ground truth the definition does not give")
        unknown = [t for t in training["traversals"] if t not in training["sources"]]
        if unknown:
            raise InputError(path, f"training names traversal(s) {', '.join(unknown)} of dataset "
                                   f"{training['dataset']!r} that its sources do not give; given: "
                                   f"{', '.join(training['sources'])}")
        clash = [t for t in training["sources"] if t in bench.traversals]
        if clash:
            raise InputError(path, f"training source(s) {', '.join(clash)} have the name of a traversal of the "
                                   "benchmark; name them apart")
        return
    for traversal in training["traversals"]:
        if traversal not in bench.traversals:
            raise InputError(path, f"training names unknown traversal {traversal!r}; defined: "
                                   f"{', '.join(bench.traversals)}")
        optional = {name for name, spec in bench.traversals.items() if spec.get("optional") and not optional_cases}
        queried = [f"{case.protocol}/{case.pair}" for case in bench.cases() if case.query_traversal == traversal
                   and not {case.db_traversal, case.query_traversal} & optional]
        if queried:
            raise InputError(path, f"training traversal {traversal!r} is the query traversal of case(s) "
                                   f"{', '.join(queried)}: an adapter must never learn from the queries it is "
                                   "evaluated on")
        closing = ["+".join(sequence) for sequence in bench.loop_closure["sequences"] if traversal in sequence] \
            if looping else []
        if closing:
            raise InputError(path, f"training traversal {traversal!r} is in loop_closure sequence(s) "
                                   f"{', '.join(closing)}, which the fitted loop_closure adapter(s) "
                                   f"{', '.join(looping)} are evaluated on: an adapter must never learn from the "
                                   "frames it is evaluated on")


def _check_examples(bench: Benchmark) -> None:
    """The adapters whose example matches are drawn are adapters of the benchmark, each once."""
    if not bench.examples:
        return
    names = [output_name(spec) for spec in bench.adapters]
    unlisted = [spec for spec in bench.examples["adapters"] if output_name(spec) not in names]
    if unlisted:
        raise InputError(bench.source, f"examples names adapter(s) {', '.join(unlisted)} that are not in the "
                                       f"benchmark's adapters ({', '.join(bench.adapters)})")
    listed = [output_name(spec) for spec in bench.examples["adapters"]]
    if len(set(listed)) != len(listed):
        raise InputError(bench.source, "examples lists the same adapter twice")


def _kind_class(path: Path, where: str, spec: dict, package: str) -> type:
    """The registered class of ``spec["kind"]`` (``package``: ``protocols`` or ``truth``)."""
    from placebench import protocols, truth

    registry = {"protocols": protocols.REGISTRY, "truth": truth.REGISTRY}[package]
    try:
        return registry.get(spec["kind"])
    except UnknownKindError as exc:
        raise InputError(path, f"invalid benchmark definition at {where}/kind: {exc}") from None


def _validate_part(path: Path, raw: dict, schema: dict, where: str) -> None:
    try:
        jsonschema.validate(raw, schema)
    except jsonschema.ValidationError as exc:
        inner = "/".join(str(p) for p in exc.absolute_path)
        raise InputError(path, f"invalid benchmark definition at {where}{'/' + inner if inner else ''}: "
                               f"{exc.message}") from exc


def _check_views(bench: Benchmark) -> None:
    """Every view a protocol runs fits the frames; sets name known views; the ranked protocol runs
    the viewpoint test."""
    path = bench.source
    for name, views in bench.view_sets.items():
        unknown = [v for v in views if v not in bench.views]
        if unknown:
            raise InputError(path, f"view set {name!r} names unknown view(s) {', '.join(unknown)}; "
                                   f"views: {', '.join(bench.views)}")
    for protocol, spec in bench.protocols.items():
        unknown = [s for s in spec.get("view_sets", ()) if s not in bench.view_sets]
        if unknown:
            raise InputError(path, f"protocol {protocol!r} names unknown view set(s) {', '.join(unknown)}; "
                                   f"sets: {', '.join(bench.view_sets)}")
        ranked = spec.get("ranked") or protocol == bench.ranked_protocol()
        if ranked and VIEWPOINT not in spec.get("view_sets", bench.view_sets):
            raise InputError(path, f"protocol {protocol!r} ranks the leaderboard, so its view_sets must include "
                                   f"{VIEWPOINT!r} (the viewpoint test)")
    width = int(bench.frames["width"])
    for name in bench.view_names():
        reason = misfit(bench.view(name), width=width)
        if reason:
            raise InputError(path, f"{reason}, and every view of a protocol's view sets is run")


def _check_soft_tolerance(path: Path, gt: dict) -> None:
    """A soft tolerance belongs to its kind of ground truth and is at least the hard one."""
    from placebench.truth import REGISTRY

    kind = REGISTRY.get(gt["kind"])
    soft_keys = {cls.soft_key for cls in REGISTRY.classes().values() if cls.soft_key}
    for key in sorted(soft_keys - {kind.soft_key}):
        if key in gt:
            raise InputError(path, f"ground_truth of kind {gt['kind']!r} takes no {key}"
                                   + (f" (its soft tolerance is {kind.soft_key})" if kind.soft_key else ""))


def _check_soft_at_least_hard(path: Path, truth) -> None:
    gt, soft_key, hard_key = truth.spec, truth.soft_key, truth.hard_key
    if soft_key in gt and hard_key in gt and gt[soft_key] < gt[hard_key]:
        raise InputError(path, f"ground_truth {soft_key} {gt[soft_key]:g} is smaller than {hard_key} "
                               f"{gt[hard_key]:g}: the soft set must hold the hard one")


def _check_references(bench: Benchmark) -> None:
    path = bench.source
    truth = bench.truth
    truth.check(bench, source=path)
    _check_soft_at_least_hard(path, truth)
    for case in bench.cases():
        for traversal in (case.db_traversal, case.query_traversal):
            if traversal not in bench.traversals:
                raise InputError(
                    path,
                    f"protocol {case.protocol!r} names unknown traversal {traversal!r}; "
                    f"defined: {', '.join(bench.traversals)}",
                )
    for name in bench.protocols:
        bench.protocol(name).check(bench, source=path)
    _check_views(bench)
    for spec in bench.adapters:
        try:
            make_adapter(spec)
        except UnknownAdapterError as exc:
            raise InputError(path, str(exc)) from exc
    names = [output_name(spec) for spec in bench.adapters]
    if len(set(names)) != len(names):
        raise InputError(path, "adapters lists the same adapter twice")
    for experiment, spec in bench.experiments.items():
        sides = [side.strip().partition("@") for text in spec.get("claim", {}).get("expect", [])
                 for side in text.split(">")]
        run = bench.view_names(bench.ranked_protocol())
        unknown_views = [view for _, _, view in sides if view and view not in run]
        if unknown_views:
            raise InputError(path, f"experiment {experiment!r}: its claim names unknown view(s) "
                                   f"{', '.join(unknown_views)}; views: {', '.join(run)}")
        unlisted = [a for a in [*spec["adapters"], *(adapter for adapter, _, _ in sides)] if output_name(a) not in names]
        if unlisted:
            raise InputError(path, f"experiment {experiment!r} names adapters not in the benchmark's adapters: "
                                   f"{', '.join(unlisted)}")
    _check_examples(bench)
    _check_table2(bench)
    if bench.loop_closure:
        for sequence in bench.loop_closure["sequences"]:
            for traversal in sequence:
                if traversal not in bench.traversals:
                    raise InputError(path, f"loop_closure names unknown traversal {traversal!r}")
        for spec in bench.loop_closure["adapters"]:
            try:
                adapter = make_adapter(spec)
            except UnknownAdapterError as exc:
                raise InputError(path, str(exc)) from exc
            if not (isinstance(adapter, DescriptorAdapter) and isinstance(adapter.search, NearestSearch)):
                raise InputError(path, f"loop_closure adapter {spec!r} is not a single-image (distance) adapter")


def _check_table2(bench: Benchmark) -> None:
    """Table 2's methods are single-image adapters of the benchmark, each named once."""
    methods = bench.tables.get("table2", {}).get("methods", [])
    if not methods:
        return
    from placebench.reporting.paper import is_single_image

    unlisted = [m for m in methods if m not in bench.adapters]
    if unlisted:
        raise InputError(bench.source, f"tables/table2/methods names adapters not in the benchmark's adapters: "
                                       f"{', '.join(unlisted)}")
    if len(set(methods)) != len(methods):
        raise InputError(bench.source, "tables/table2/methods lists the same adapter twice")
    sequential = [m for m in methods if not is_single_image(m)]
    if sequential:
        raise InputError(bench.source, f"tables/table2/methods: {', '.join(sequential)} is not a single-image "
                                       "(distance) adapter; Table 2 compares single-image methods")
