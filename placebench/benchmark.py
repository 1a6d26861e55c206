"""Benchmark definitions: YAML files in ``benchmarks/`` naming traversals, ground truth, protocols
and adapters. Loading validates the file against ``schemas/benchmark.schema.yaml`` and checks
every cross-reference (traversals named by protocols, adapters known to the registry).

A *case* is one evaluation unit: a protocol applied to one database/query pair, named
``{protocol}/{pair}``; season pairs are named ``{db}-{query}``, alternate-frame splits
``{traversal}-o{num}of{den}``.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from placebench.adapters import DescriptorAdapter, NearestSearch
from placebench.errors import InputError
from placebench.registry import UnknownAdapterError, make_adapter, output_name
from placebench.views import VIEWS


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
    route_map: dict[str, Any] | None = None
    statistics: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Settings of the bootstrap intervals and paired tests (:class:`placebench.stats.BootstrapSettings`)."""
    training: dict[str, Any] | None = None
    """The training data of the adapters that declare a fit stage: ``name``, ``traversals``, ``rate``."""

    @property
    def has_soft_truth(self) -> bool:
        """True when the ground truth has a soft set beside the hard one: a soft tolerance
        (``soft_tolerance_frames``, ``soft_radius_m``) or a file that stores one (``vpr-tutorial``)."""
        gt = self.ground_truth
        return any(key in gt for key in SOFT_KEYS.values()) or gt.get("format") in SOFT_FORMATS

    @property
    def adapter_outputs(self) -> tuple[str, ...]:
        """Stable output names of the adapters, in definition order."""
        return tuple(output_name(spec) for spec in self.adapters)

    def cases(self) -> list[Case]:
        """Every case of every protocol, in definition order."""
        found: list[Case] = []
        base_rate = rate_token(self.frames["fps"])
        for protocol, spec in self.protocols.items():
            if spec["kind"] == "season_pairs":
                for db, query in self.season_pairs(protocol):
                    found.append(Case(protocol, f"{db}-{query}", "season_pairs", db, query, base_rate))
            else:
                for text in spec["offsets"]:
                    offset = Fraction(text)
                    found.append(
                        Case(
                            protocol,
                            f"{spec['traversal']}-o{offset.numerator}of{offset.denominator}",
                            "alternate_split",
                            spec["traversal"],
                            spec["traversal"],
                            rate_token(spec["fps"]),
                            offset=offset,
                            step_s=float(spec["step_s"]) if "step_s" in spec else None,
                            tolerance_frames=int(spec.get("tolerance_frames", 0)),
                            step_frames=int(spec["step_frames"]) if "step_frames" in spec else None,
                        )
                    )
        return found

    def season_pairs(self, protocol: str) -> list[tuple[str, str]]:
        """(database, query) traversal pairs of a season-pair protocol; ``all`` = every pairing."""
        pairs = self.protocols[protocol]["pairs"]
        if pairs == "all":
            return list(itertools.combinations(self.traversals, 2))
        return [(db, query) for db, query in pairs]

    def case(self, protocol: str, pair: str) -> Case:
        for candidate in self.cases():
            if candidate.protocol == protocol and candidate.pair == pair:
                return candidate
        raise KeyError(f"benchmark {self.name!r} has no case {protocol}/{pair}")

    def ranked_protocol(self) -> str:
        """The protocol whose full-view results rank the leaderboard: the first season-pair protocol marked
        ``ranked`` (default: the first season-pair protocol, else the first protocol)."""
        season = [name for name, spec in self.protocols.items() if spec["kind"] == "season_pairs"]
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
    for name, spec in bench.protocols.items():
        if spec["kind"] == "season_pairs" and spec["pairs"] != "all":
            spec = {**spec, "pairs": [p for p in spec["pairs"] if not set(p) & set(absent)]}
            if not spec["pairs"]:
                continue
        if spec["kind"] == "alternate_split" and spec["traversal"] in absent:
            continue
        protocols[name] = spec
    return dataclasses.replace(bench, traversals=traversals, protocols=protocols), absent


#: The hard tolerance of each kind of ground truth and the name of its soft one.
SOFT_KEYS = {"frame_sync": "soft_tolerance_frames", "position": "soft_radius_m", "utm": "soft_radius_m"}
HARD_KEYS = {"frame_sync": "tolerance_frames", "position": "radius_m", "utm": "radius_m"}
#: Ground-truth file formats that store a soft set.
SOFT_FORMATS = ("vpr-tutorial",)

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
    ground_truth = {"max_gap_s": 3, **raw["ground_truth"]}
    traversals = raw["traversals"]
    if ground_truth["kind"] == "utm":
        from placebench.readers.utm import RADIUS_M

        # UTM-named images carry no frame number: they are taken in file-name order
        ground_truth = {"radius_m": RADIUS_M, **ground_truth}
        traversals = {name: {"order": "name", **spec} for name, spec in traversals.items()}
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
        statistics=raw.get("statistics", {}),
        training=_training(raw.get("training"), fps=frames["fps"]),
    )
    _check_references(bench)
    _check_training(bench)
    return bench


def _training(spec: dict | None, *, fps) -> dict | None:
    if spec is None:
        return None
    return {"name": spec.get("name", "+".join(spec["traversals"])), "traversals": list(spec["traversals"]),
            "rate": rate_token(spec.get("fps", fps))}


def _check_training(bench: Benchmark) -> None:
    """Training traversals exist and are never a traversal a case queries; an adapter that fits
    has training data."""
    from placebench.registry import inner_spec

    path, training = bench.source, bench.training
    fitting = [spec for spec in bench.adapters if getattr(make_adapter(inner_spec(spec) or spec), "fits", False)]
    looping = [spec for spec in (bench.loop_closure or {}).get("adapters", ())
               if getattr(make_adapter(inner_spec(spec) or spec), "fits", False)]
    if looping:
        raise InputError(path, f"loop_closure adapter(s) {', '.join(looping)} must be fitted, and loop closure "
                               "describes its sequences without a fit stage")
    if fitting and training is None:
        raise InputError(path, f"adapter(s) {', '.join(fitting)} must be fitted before they describe, and the "
                               "definition names no training data (training: {traversals: [...]})")
    if training is None:
        return
    for traversal in training["traversals"]:
        if traversal not in bench.traversals:
            raise InputError(path, f"training names unknown traversal {traversal!r}; defined: "
                                   f"{', '.join(bench.traversals)}")
        queried = [f"{case.protocol}/{case.pair}" for case in bench.cases() if case.query_traversal == traversal]
        if queried:
            raise InputError(path, f"training traversal {traversal!r} is the query traversal of case(s) "
                                   f"{', '.join(queried)}: an adapter must never learn from the queries it is "
                                   "evaluated on")


def _check_views(bench: Benchmark) -> None:
    """Every view of the viewpoint test must fit the benchmark's frames."""
    from placebench.views import VIEWS, view

    width = int(bench.frames["width"])
    for name in VIEWS:
        spec = view(name, width=width)
        for side, columns in (("database", spec.db_columns), ("query", spec.query_columns)):
            if columns is not None and (columns[0] < 0 or columns[1] > width or columns[1] - columns[0] < 1):
                raise InputError(
                    bench.source, f"frames.width {width} is too narrow for view {name!r}: its {side} crop takes "
                                  f"columns {columns[0]}..{columns[1] - 1}, and every benchmark runs every view of "
                                  "the viewpoint test")


def _check_soft_tolerance(path: Path, gt: dict) -> None:
    """A soft tolerance belongs to its kind of ground truth and is at least the hard one."""
    soft_key, hard_key = SOFT_KEYS.get(gt["kind"]), HARD_KEYS.get(gt["kind"])
    for key in sorted(set(SOFT_KEYS.values()) - {soft_key}):
        if key in gt:
            raise InputError(path, f"ground_truth of kind {gt['kind']!r} takes no {key}"
                                   + (f" (its soft tolerance is {soft_key})" if soft_key else ""))
    if soft_key in gt and hard_key in gt and gt[soft_key] < gt[hard_key]:
        raise InputError(path, f"ground_truth {soft_key} {gt[soft_key]:g} is smaller than {hard_key} "
                               f"{gt[hard_key]:g}: the soft set must hold the hard one")


def _check_references(bench: Benchmark) -> None:
    path = bench.source
    gt = bench.ground_truth
    if gt["kind"] == "position":
        if "radius_m" not in gt:
            raise InputError(path, "ground_truth of kind 'position' needs radius_m")
        no_gps = [name for name, spec in bench.traversals.items() if "gps" not in spec]
        if no_gps:
            raise InputError(path, f"position ground truth needs a gps log for traversal(s) {', '.join(no_gps)}")
    if gt["kind"] == "frame_sync" and "tolerance_frames" not in gt:
        raise InputError(path, "ground_truth of kind 'frame_sync' needs tolerance_frames")
    if gt["kind"] == "pairs" and "file" not in gt:
        raise InputError(path, "ground_truth of kind 'pairs' needs file")
    if gt["kind"] == "utm":
        videos = [name for name, spec in bench.traversals.items() if "images" not in spec]
        if videos:
            raise InputError(path, f"ground_truth of kind 'utm' reads UTM-named images; traversal(s) "
                                   f"{', '.join(videos)} are not image folders")
    _check_soft_tolerance(path, gt)
    _check_views(bench)
    for case in bench.cases():
        if case.kind == "season_pairs" and case.db_traversal == case.query_traversal:
            raise InputError(path, f"protocol {case.protocol!r} pairs traversal {case.db_traversal!r} with itself: "
                                   "every query would find itself (R@1 = 1); pair two different traversals")
        for traversal in (case.db_traversal, case.query_traversal):
            if traversal not in bench.traversals:
                raise InputError(
                    path,
                    f"protocol {case.protocol!r} names unknown traversal {traversal!r}; "
                    f"defined: {', '.join(bench.traversals)}",
                )
        if case.kind == "alternate_split" and "video" not in bench.traversals[case.db_traversal]:
            raise InputError(path, f"protocol {case.protocol!r}: the alternate-frame split needs a video traversal")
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
        unknown_views = [view for _, _, view in sides if view and view not in VIEWS]
        if unknown_views:
            raise InputError(path, f"experiment {experiment!r}: its claim names unknown view(s) "
                                   f"{', '.join(unknown_views)}; views: {', '.join(VIEWS)}")
        unlisted = [a for a in [*spec["adapters"], *(adapter for adapter, _, _ in sides)] if output_name(a) not in names]
        if unlisted:
            raise InputError(path, f"experiment {experiment!r} names adapters not in the benchmark's adapters: "
                                   f"{', '.join(unlisted)}")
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
