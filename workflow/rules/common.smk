# Configuration, benchmark definitions and the helper functions the rules use. Every rule runs one
# stage of the placebench command line (placebench.stages), given to it as params.cli.
import json
import re
import shlex
import sys
from functools import cache
from pathlib import Path
from types import SimpleNamespace

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from placebench.adapters.features import describer_name, describer_spec, side_windows, union_selection
from placebench.adapters.registry import display_label, make_adapter, output_name
from placebench.adapters.tiles import is_tiled, read_tile_plan, tile_files, view_argument
from placebench.pipeline import dataset_available, training_dataset_available
from placebench.protocols.benchmark import load_benchmark, present_traversals, rate_token
from placebench.reporting.examples import example_input, example_pictures
from placebench.reporting.pairmatrix import matrix_describers, pair_matrices


validate(config, schema="../schemas/config.schema.yaml")

# The placebench command line of this Python: shell jobs start faster than run: jobs.
PLACEBENCH = f"{shlex.quote(sys.executable)} -m placebench.cli"

EMBEDDED_DIR = config["data"].get("embedded") or "resources/embedded"
REPORTS = config.get("reports", "reports")

BENCHMARKS = {}
SKIPPED = {}
for definition in config["benchmarks"]:
    bench = load_benchmark(definition)
    reason = dataset_available(bench, config["data"], generated={"embedded": EMBEDDED_DIR})
    if not reason and bench.training and bench.training["dataset"]:
        reason = training_dataset_available(bench, config["data"], generated={"embedded": EMBEDDED_DIR})
    if reason:
        if workflow.is_main_process:
            print(f"placebench: skipping benchmark {bench.name!r}: {reason}", file=sys.stderr)
        SKIPPED[bench.name] = reason
        continue
    bench, absent = present_traversals(bench, config["data"][bench.dataset])
    for traversal in absent:
        if workflow.is_main_process:
            print(f"placebench: benchmark {bench.name!r}: optional traversal {traversal!r} is absent, skipped",
                  file=sys.stderr)
    BENCHMARKS[bench.name] = bench


if not BENCHMARKS:
    raise WorkflowError(
        "placebench: no benchmark can run; "
        + "; ".join(f"{name}: {reason}" for name, reason in SKIPPED.items())
    )


def _alternatives(names):
    return "|".join(re.escape(n) for n in sorted(set(names))) or "(?!)"


wildcard_constraints:
    benchmark=_alternatives(BENCHMARKS),
    protocol=_alternatives(p for b in BENCHMARKS.values() for p in b.protocols),
    pair=_alternatives(c.pair for b in BENCHMARKS.values() for c in b.cases()),
    adapter=_alternatives(
        [a for b in BENCHMARKS.values() for a in b.adapter_outputs]
        + [output_name(a) for b in BENCHMARKS.values() if b.loop_closure for a in b.loop_closure["adapters"]]
    ),
    traversal=_alternatives([t for b in BENCHMARKS.values() for t in b.traversals]
                            + [t for b in BENCHMARKS.values() if b.training for t in b.training["sources"]]),
    rate=r"[0-9.]+fps|native",
    view=_alternatives(v for b in BENCHMARKS.values() for v in b.view_names()),
    sequence=_alternatives(s for b in BENCHMARKS.values() for s in b.loop_sequences()),


def dataset_dir(dataset):
    """The folder of a dataset key: the config's, or the embedded dataset's, which the workflow renders."""
    return Path(EMBEDDED_DIR if dataset == "embedded" else config["data"][dataset])


def data_dir(bench):
    return dataset_dir(bench.dataset)


def benchmark_arguments(wildcards):
    """A stage's benchmark on its command line: the definition file and ``--data`` the dataset's folder."""
    bench = BENCHMARKS[wildcards.benchmark]
    return f"{shlex.quote(str(bench.source))} --data {shlex.quote(str(data_dir(bench)))}"


def options(pairs):
    """``[(option, value or list of values), ...]`` as command-line words, values quoted; a None
    value or an empty list leaves its option out."""
    words = []
    for option, value in pairs:
        values = [value] if isinstance(value, (str, int, float, Path)) else list(value or [])
        if value is None or not values:
            continue
        words.extend([option, *(shlex.quote(str(v)) for v in values)])
    return " ".join(words)


def input_options(wildcards, input):
    """Every named input of a job as an option: ``db_frames`` -> ``--db-frames PATH`` (a list: its paths)."""
    return options((f"--{name.replace('_', '-')}", value) for name, value in input.items())


def embedded_folder(wildcards, output):
    return str(Path(output.card).parent)


def embedded_options():
    """The embedded dataset's generator options of the config: its seed and a shorter duration."""
    embedded = config.get("embedded", {})
    return options([("--seed", embedded.get("seed", 2013)), ("--duration-s", embedded.get("duration_s"))])


def all_reports():
    return expand(f"{REPORTS}/{{benchmark}}/report.{{ext}}", benchmark=sorted(BENCHMARKS), ext=["md", "html"])


def bundle_inputs(wildcards):
    """What a benchmark's bundle is made from: its tables, the report's provenance, frames and cases."""
    bench = BENCHMARKS[wildcards.benchmark]
    inputs = report_inputs(wildcards)
    return {
        "tables": [inputs["metrics"], inputs["curves"], inputs["queries"]],
        "provenance": f"{REPORTS}/{bench.name}/provenance.json",
        "frames": [f"results/frames/{bench.name}/{t}/{bench.sample_rate(t)}.parquet"
                   for t in bench.traversals if bench.sample_rate(t)],
        "cases": [f"results/cases/{bench.name}/{c.protocol}/{c.pair}/{part}.parquet"
                  for c in bench.cases() for part in ("db", "query", "gt")],
        "costs": f"results/costs/{bench.name}.json",
        "figures": loop_figures(bench) + inputs["route_map"] + [m["path"] for m in pair_matrices(bench, reports=REPORTS)],
    }


def cost_runs(wildcards):
    """Per adapter of the benchmark, on the ranked protocol's cases: the benchmark files of its
    match and tile jobs, the cases' query frame tables and, for an adapter with a describe stage,
    the benchmark files of the describe jobs of the cases' traversals (each once), the folders
    they wrote, the first case's query features folder and, where its describer fits, the
    benchmark file of the fit job (placebench.reporting.costs)."""
    bench = BENCHMARKS[wildcards.benchmark]
    protocol = bench.ranked_protocol()
    runs = {}
    for name, spec in zip(bench.adapter_outputs, bench.adapters):
        jobs, queries = [], []
        describe = {"jobs": [], "features": [], "query_features": None} if adapter_is_tiled(spec) else None
        for case in bench.cases():
            if case.protocol != protocol:
                continue
            job = SimpleNamespace(benchmark=bench.name, protocol=protocol, pair=case.pair, adapter=name)
            jobs.append(f"logs/benchmarks/matches/{bench.name}/{protocol}/{case.pair}/{name}.tsv")
            jobs += [tile.replace("results/tiles/", "logs/benchmarks/tiles/", 1).removesuffix(".npy") + ".tsv"
                     for tile in adapter_inputs(job).get("tiles", [])]
            queries.append(f"{case_dir(job)}/query.parquet")
            if describe is not None:
                folders = case_features(job)
                for folder in folders:
                    if folder not in describe["features"]:
                        describe["features"].append(folder)
                        describe["jobs"].append(folder.replace("results/features/", "logs/benchmarks/features/", 1)
                                                + ".tsv")
                describe["query_features"] = describe["query_features"] or folders[1]
        runs[name] = {"jobs": jobs, "queries": queries, "describe": describe, "fit": fit_benchmark_file(bench, spec)}
    return runs


def fit_benchmark_file(bench, spec):
    """The benchmark file of the fit job of ``spec``'s describer (``rule fit``); None where it does not fit."""
    if not (adapter_is_tiled(spec) and describer_fits(describer_spec(spec))):
        return None
    model = fitted_model(bench.name, describer_name(spec))
    return model.replace("results/models/", "logs/benchmarks/models/", 1) + ".tsv"


def ranked_view_count(wildcards):
    """How many views every match job of the ranked protocol computes."""
    bench = BENCHMARKS[wildcards.benchmark]
    return len(bench.view_names(bench.ranked_protocol()))


def cost_inputs(wildcards):
    inputs = []
    for run in cost_runs(wildcards).values():
        inputs += [*run["jobs"], *run["queries"]]
        if run["describe"] is not None:
            inputs += [*run["describe"]["jobs"], *run["describe"]["features"]]
        if run["fit"] is not None:
            inputs.append(run["fit"])
    return list(dict.fromkeys(inputs))


def traversal_source(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    spec, dataset = bench.traversal_source(wildcards.traversal)
    return str(dataset_dir(dataset) / (spec.get("video") or spec["images"]))


def traversal_arguments(wildcards):
    """The frames stage's benchmark: the definition and ``--data`` the folder of the traversal's
    dataset (another dataset's, for a training traversal of it)."""
    bench = BENCHMARKS[wildcards.benchmark]
    dataset = bench.traversal_source(wildcards.traversal)[1]
    return f"{shlex.quote(str(bench.source))} --data {shlex.quote(str(dataset_dir(dataset)))}"


def positions_inputs(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    spec = bench.traversals[wildcards.traversal]
    inputs = {
        "frames": f"results/frames/{bench.name}/{wildcards.traversal}/{wildcards.rate}.parquet",
        "gps": str(data_dir(bench) / spec["gps"]),
    }
    if "gps_clock_card" in spec:
        inputs["card"] = str(data_dir(bench) / spec["gps_clock_card"])
    return inputs


def traversal_spec(wildcards):
    return BENCHMARKS[wildcards.benchmark].traversals[wildcards.traversal]


def gps_max_gap(wildcards):
    return BENCHMARKS[wildcards.benchmark].ground_truth["max_gap_s"]


def case_inputs(wildcards):
    """The files the case's protocol builds it from (placebench.protocols), by input name."""
    bench = BENCHMARKS[wildcards.benchmark]
    case = bench.case(wildcards.protocol, wildcards.pair)
    return bench.protocol(case.protocol).inputs(
        bench, case, data_dir=data_dir(bench),
        frames=lambda traversal: f"results/frames/{bench.name}/{traversal}/{case.rate}.parquet",
        positions=lambda traversal: f"results/positions/{bench.name}/{traversal}/{case.rate}.parquet")


def evaluate_inputs(wildcards):
    """A case's ground truth, queries and matches, and its soft ground truth where the benchmark has one."""
    bench = BENCHMARKS[wildcards.benchmark]
    case = f"results/cases/{bench.name}/{wildcards.protocol}/{wildcards.pair}"
    inputs = {"gt": f"{case}/gt.parquet", "query": f"{case}/query.parquet", "matches": case_matches(wildcards)}
    if bench.has_soft_truth:
        inputs["soft"] = f"{case}/soft.parquet"
    return inputs


def adapter_spec(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    return dict(zip(bench.adapter_outputs, bench.adapters))[wildcards.adapter]


def case_name(wildcards):
    return f"{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}"


def benchmark_parts(wildcards, kind):
    bench = BENCHMARKS[wildcards.benchmark]
    return [f"results/metrics/{bench.name}/{case.protocol}/{case.pair}.{kind}.parquet" for case in bench.cases()]


def metric_parts(wildcards):
    return benchmark_parts(wildcards, "metrics")


def curve_parts(wildcards):
    return benchmark_parts(wildcards, "curves")


def query_parts(wildcards):
    return benchmark_parts(wildcards, "queries")


def case_runs(wildcards):
    """One entry per matches file of a case: every adapter of the benchmark on every view of its protocol."""
    bench = BENCHMARKS[wildcards.benchmark]
    base = f"results/matches/{bench.name}/{wildcards.protocol}/{wildcards.pair}"
    return [
        {"spec": spec, "view": view, "path": f"{base}/{output_name(spec)}/{view}.parquet"}
        for spec in bench.adapters
        for view in bench.view_names(wildcards.protocol)
    ]


def case_matches(wildcards):
    return [run["path"] for run in case_runs(wildcards)]


def evaluate_options(wildcards, input):
    """The evaluate-case stage's runs (``--run ADAPTER VIEW MATCHES`` each) and the soft ground truth."""
    runs = " ".join(options([("--run", (run["spec"], run["view"], run["path"]))]) for run in case_runs(wildcards))
    return f"{runs} {options([('--soft', input.get('soft'))])}".strip()


def report_inputs(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    frames = [
        f"results/frames/{bench.name}/{traversal}/{rate}.parquet"
        for traversal in bench.traversals
        for rate in bench.frame_rates(traversal)
    ]
    return {
        "metrics": f"results/tables/{bench.name}/metrics.parquet",
        "curves": f"results/tables/{bench.name}/curves.parquet",
        "queries": f"results/tables/{bench.name}/queries.parquet",
        "frames": frames,
        "loops": loop_targets(bench),
        "examples": example_targets(bench),
        "route_logs": list(route_logs(bench).values()),
        "route_map": [f"{REPORTS}/{bench.name}/route_map.{ext}" for ext in ("png", "parquet")] if route_logs(bench) else [],
        "models": report_models(bench),
    }


def report_models(bench):
    """The model folders of the benchmark's fitted describers (each once), for the report's 'Trained on'."""
    fitted = [describer_name(spec) for spec in bench.adapters
              if adapter_is_tiled(spec) and describer_fits(describer_spec(spec))]
    return [fitted_model(bench.name, describer) for describer in dict.fromkeys(fitted)]


def route_logs(bench):
    """The route map's logs, name -> path, or none when the map's dataset is not configured."""
    spec = bench.route_map
    folder = config["data"].get(spec["dataset"]) if spec else None
    if not folder or not Path(folder).is_dir():
        return {}
    return {name: str(Path(folder) / file) for name, file in spec["logs"].items()}


def report_route_logs(wildcards):
    return list(route_logs(BENCHMARKS[wildcards.benchmark]).values())


def route_log_options(wildcards):
    """The route map's logs as ``--log NAME=PATH`` options (the route-map stage)."""
    return named_log_options(BENCHMARKS[wildcards.benchmark], option="--log")


def named_log_options(bench, *, option):
    return options((option, f"{name}={path}") for name, path in route_logs(bench).items())


def report_options(wildcards, input):
    """The report stage's lists of inputs and its route map (logs and counts table) where it has one."""
    counts = next((f for f in input.route_map if f.endswith(".parquet")), None)
    lists = [options([(f"--{name}", input.get(name))]) for name in ("frames", "loops", "models")]
    logs = named_log_options(BENCHMARKS[wildcards.benchmark], option="--route-log")
    return " ".join([*lists, logs, options([("--route-counts", counts)])])


def report_dir(wildcards):
    return f"{REPORTS}/{wildcards.benchmark}"


def loop_targets(bench):
    return [
        f"results/loops/{bench.name}/{sequence}/{output_name(spec)}.parquet"
        for sequence in bench.loop_sequences()
        for spec in bench.loop_closure["adapters"]
    ]


def pair_matrix_outputs(bench):
    """The distance-matrix pictures of one case of ``bench`` (wildcards protocol and pair), one per
    describer, in the order of matrix_describers."""
    return [f"{REPORTS}/{{benchmark}}/matrices/{{protocol}}/{{pair}}/{name}.png" for name in matrix_describers(bench)]


def _pair_matrix_folders(wildcards):
    """(variant, database features folder, query features folder) of every describer of a case."""
    case = BENCHMARKS[wildcards.benchmark].case(wildcards.protocol, wildcards.pair)
    return [(spec, *(traversal_features(wildcards.benchmark, traversal, case.rate, name)
                     for traversal in (case.db_traversal, case.query_traversal)))
            for name, spec in matrix_describers(BENCHMARKS[wildcards.benchmark]).items()]


def pair_matrix_features(wildcards):
    """The features folders of a case's database and query traversals, of every describer."""
    return [folder for _, *folders in _pair_matrix_folders(wildcards) for folder in folders]


def pair_matrix_options(wildcards, output):
    """``--matrix SPEC DB_FEATURES QUERY_FEATURES PNG TITLE`` of every describer of a case."""
    return options(("--matrix", [spec, db, query, out, f"{wildcards.pair}, {display_label(spec)}"])
                   for (spec, db, query), out in zip(_pair_matrix_folders(wildcards), output))


def loop_figures(bench):
    return [
        f"{REPORTS}/{bench.name}/loops/{sequence}-{output_name(spec)}.png"
        for sequence in bench.loop_sequences()
        for spec in bench.loop_closure["adapters"]
    ]


def loop_inputs(wildcards):
    """The sequence's frames at the input the adapter declares, their positions where the ground
    truth is by position, and the adapter's model where it fits."""
    bench = BENCHMARKS[wildcards.benchmark]
    rate = rate_token(bench.frames["fps"])
    traversals = bench.loop_sequences()[wildcards.sequence]
    spec = loop_adapter_spec(wildcards)
    inputs = {"frames": [input_frames(bench.name, t, rate, spec) for t in traversals]}
    if bench.truth.positions:
        inputs["positions"] = [f"results/positions/{bench.name}/{t}/{rate}.parquet" for t in traversals]
    if describer_fits(spec):
        inputs["model"] = fitted_model(bench.name, describer_name(spec))
    return inputs


def loop_adapter_spec(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    return {output_name(spec): spec for spec in bench.loop_closure["adapters"]}[wildcards.adapter]


def example_targets(bench):
    """The example-match pictures of the benchmark's ``examples`` (placebench.reporting.examples)."""
    return [f"{REPORTS}/{bench.name}/{picture['path']}" for picture in example_pictures(bench)]


@cache
def examples_input(benchmark):
    return example_input(BENCHMARKS[benchmark])


def example_inputs(wildcards):
    """A case's sides, ground truth and the adapter's matches on the full images, and the frame tables
    of its traversals in the input the pictures show."""
    bench = BENCHMARKS[wildcards.benchmark]
    case = bench.case(wildcards.protocol, wildcards.pair)
    name = examples_input(bench.name)
    return {
        "db": f"{case_dir(wildcards)}/db.parquet",
        "query": f"{case_dir(wildcards)}/query.parquet",
        "gt": f"{case_dir(wildcards)}/gt.parquet",
        "matches": f"results/matches/{bench.name}/{case.protocol}/{case.pair}/{wildcards.adapter}/full.parquet",
        "frames": [frames_file(bench.name, t, case.rate, name) for t in (case.db_traversal, case.query_traversal)],
    }


def example_picture(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    return next(p for p in example_pictures(bench) if (p["protocol"], p["pair"], p["adapter"])
                == (wildcards.protocol, wildcards.pair, wildcards.adapter))


def example_spec(wildcards):
    return example_picture(wildcards)["spec"]


def example_title(wildcards):
    return f"{wildcards.benchmark} {wildcards.pair}: {example_picture(wildcards)['label']}"


def example_queries(wildcards):
    return BENCHMARKS[wildcards.benchmark].examples["queries"]


def cost_runs_json(wildcards):
    return json.dumps(cost_runs(wildcards), sort_keys=True)


# -- tiles, features and adapter runs (tiles.smk, adapters.smk) ---------------------------------------


def case_dir(wildcards):
    return f"results/cases/{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}"


@cache
def adapter_is_tiled(spec):
    return is_tiled(make_adapter(spec))


def tile_plan_of(wildcards):
    """The case's tile plan file (a checkpoint's output: asking for it waits for the checkpoint)."""
    return checkpoints.tile_plan.get(
        benchmark=wildcards.benchmark, protocol=wildcards.protocol, pair=wildcards.pair
    ).output[0]


def traversal_features(benchmark, traversal, rate, describer):
    """The folder of a describer's features of one traversal at one frame rate."""
    return f"results/features/{benchmark}/{traversal}/{rate}/{describer}"


def frame_width(wildcards):
    return BENCHMARKS[wildcards.benchmark].frames["width"]


def case_features(wildcards):
    """The features folders (database traversal, query traversal) the adapter's tiles of a case read."""
    case = BENCHMARKS[wildcards.benchmark].case(wildcards.protocol, wildcards.pair)
    describer = describer_name(adapter_spec(wildcards))
    return [traversal_features(wildcards.benchmark, traversal, case.rate, describer)
            for traversal in (case.db_traversal, case.query_traversal)]


def case_sides(wildcards):
    """The frame tables of a case's database and query sides."""
    return [f"{case_dir(wildcards)}/{side}.parquet" for side in ("db", "query")]


def traversal_windows(bench, traversal, rate):
    """The column windows the views of every case see of ``traversal`` at ``rate``, in case and
    view order: what its describe job writes, over all of the traversal's frames (each case side
    takes its rows by frame index, so a case that cannot be built holds back no other case)."""
    width = bench.frames["width"]
    found = []
    for case in bench.cases():
        for side, name in (("db", case.db_traversal), ("query", case.query_traversal)):
            if name == traversal and case.rate == rate:
                found += side_windows(side, views=bench.views_of(case.protocol), width=width)
    return list(dict.fromkeys(found))


def traversal_selection(bench, traversal, rate):
    """The frames of ``traversal`` at ``rate`` that its cases use (None: every frame), from the
    protocols alone (placebench.adapters.features.FrameSelection)."""
    return union_selection([bench.protocol(case.protocol).frames_seen(bench, case) for case in bench.cases()
                            if traversal in (case.db_traversal, case.query_traversal) and case.rate == rate])


def input_selection_option(wildcards):
    """``--select`` of an adapter's input frames: the frames the traversal's cases use at the rate,
    by source frame number (an alternate split at the native rate), where nothing else reads them
    (training data, loop-closure sequences, example pictures take every frame)."""
    bench = BENCHMARKS[wildcards.benchmark]
    rate, traversal = wildcards.rate, wildcards.traversal
    training = bench.training and traversal in bench.training["traversals"] and bench.training["rate"] == rate
    looping = rate == rate_token(bench.frames["fps"]) and any(traversal in s for s in bench.loop_sequences().values())
    select = None if training or looping else traversal_selection(bench, traversal, rate)
    # by source frame number only: a selection by position would not hold again in the selected table,
    # which the describe job selects from
    if select is None or select.by != "frame":
        return ""
    return f"--select {shlex.quote(select.argument())}"


def describe_arguments(wildcards):
    bench = BENCHMARKS[wildcards.benchmark]
    windows = traversal_windows(bench, wildcards.traversal, wildcards.rate)
    select = traversal_selection(bench, wildcards.traversal, wildcards.rate)
    chosen = [] if select is None else [("--select", select.argument())]
    return f"{options([('--window', w) for w in windows] + chosen)} --columns-of {bench.frames['width']}"


def describers(bench):
    """The benchmark's describer specs by name: its adapters' and its loop-closure adapters'."""
    specs = [*bench.adapters, *(bench.loop_closure or {}).get("adapters", ())]
    return {describer_name(spec): describer_spec(spec) for spec in specs}


def describer_of(wildcards):
    return describers(BENCHMARKS[wildcards.benchmark])[wildcards.describer]


@cache
def describer_fits(spec):
    return make_adapter(spec).fits


@cache
def input_frames(benchmark, traversal, rate, spec):
    """The frame table of a traversal at ``rate`` in the input the adapter ``spec`` declares: the
    benchmark's frames, or ``<rate>-<input>.parquet`` (placebench.adapters.Input)."""
    bench = BENCHMARKS[benchmark]
    return frames_file(benchmark, traversal, rate, make_adapter(spec).input.name((bench.frames["width"], bench.frames["height"])))


def frames_file(benchmark, traversal, rate, input_name):
    """``results/frames/<benchmark>/<traversal>/<rate>[-<input name>].parquet``; no name: the benchmark's frames."""
    suffix = f"-{input_name}" if input_name else ""
    return f"results/frames/{benchmark}/{traversal}/{rate}{suffix}.parquet"


def fitted_model(benchmark, describer):
    """The folder of a describer's model, fitted on the benchmark's training data."""
    return f"results/models/{benchmark}/{BENCHMARKS[benchmark].training['name']}/{describer}"


def describe_inputs(wildcards):
    """A traversal's frames and, for an adapter that fits, its model."""
    inputs = {"frames": input_frames(wildcards.benchmark, wildcards.traversal, wildcards.rate, describer_of(wildcards))}
    if describer_fits(describer_of(wildcards)):
        inputs["model"] = fitted_model(wildcards.benchmark, wildcards.describer)
    return inputs


def model_argument(wildcards, input):
    return f"--model {shlex.quote(input.model)}" if "model" in input.keys() else ""


def training_frames(wildcards):
    training = BENCHMARKS[wildcards.benchmark].training
    return [input_frames(wildcards.benchmark, t, training["rate"], describer_of(wildcards))
            for t in training["traversals"]]


@cache
def describer_needs_places(spec):
    return getattr(make_adapter(spec), "fit_needs_places", False)


def fit_inputs(wildcards):
    """The training frames and, for a describer whose fit learns which frames show the same place
    from ground truth by position, the training traversals' positions at the training rate."""
    bench = BENCHMARKS[wildcards.benchmark]
    inputs = {"frames": training_frames(wildcards)}
    if describer_needs_places(describer_of(wildcards)) and bench.truth.positions:
        inputs["positions"] = [f"results/positions/{bench.name}/{t}/{bench.training['rate']}.parquet"
                               for t in bench.training["traversals"]]
    return inputs


def fit_places_options(wildcards, input):
    """``--places DEFINITION [--positions ...]`` for a describer whose fit learns from places."""
    if not describer_needs_places(describer_of(wildcards)):
        return ""
    return options([("--places", str(BENCHMARKS[wildcards.benchmark].source)), ("--positions", input.get("positions"))])


def adapter_inputs(wildcards):
    """The case; for a tiled adapter also its tile plan and, when the case has more than one tile,
    every tile, else the case's features (a case of one tile is computed by the match job itself)."""
    inputs = {"db": f"{case_dir(wildcards)}/db.parquet", "query": f"{case_dir(wildcards)}/query.parquet"}
    if not adapter_is_tiled(adapter_spec(wildcards)):
        return inputs
    inputs["plan"] = tile_plan_of(wildcards)
    plan = read_tile_plan(inputs["plan"])
    if len(plan.tiles) > 1:
        tiles_dir = f"results/tiles/{wildcards.benchmark}/{wildcards.protocol}/{wildcards.pair}/{wildcards.adapter}"
        inputs["tiles"] = list(tile_files(tiles_dir, plan).values())
    else:
        inputs["features"] = case_features(wildcards)
    return inputs


def adapter_features_dir(wildcards):
    """The features folders of the case's traversals where the match job computes its one tile
    from features, else None."""
    if not adapter_is_tiled(adapter_spec(wildcards)):
        return None
    return case_features(wildcards)


def adapter_view_options(wildcards, output):
    """``--view NAME:DBWINDOW:QUERYWINDOW --out MATCHES`` for every view of the case's protocol, in the
    order of the rule's outputs."""
    views = BENCHMARKS[wildcards.benchmark].views_of(wildcards.protocol)
    return " ".join(options([("--view", view_argument(view)), ("--out", path)]) for view, path in zip(views, output))


def tile_view_arguments(wildcards):
    """The tile job's views, in the order of the matches' views: ``--view NAME:DBWINDOW:QUERYWINDOW`` each."""
    bench = BENCHMARKS[wildcards.benchmark]
    return options([("--view", view_argument(view)) for view in bench.views_of(wildcards.protocol)])


#: A case of at most this many (database x query) pairs is matched on one thread: two such jobs run side by side.
ONE_THREAD_PAIRS = 2000 * 2000


def match_threads(wildcards, input):
    """Threads of an adapter job: 2 for a large case (its tile plan's database x query pairs), else 1."""
    plan = input.get("plan")
    if not plan:
        return 2
    found = read_tile_plan(plan)
    return 2 if found.n_db * found.n_query > ONE_THREAD_PAIRS else 1


def adapter_input_options(wildcards, input):
    """The adapter job's case and, for a tiled adapter, its tile plan, its tiles (several) or else its
    case's features folder (none before the tile plan's checkpoint has run)."""
    return options([("--db", input.get("db")), ("--query", input.get("query")), ("--plan", input.get("plan")),
                    ("--tile", input.get("tiles")), ("--features", adapter_features_dir(wildcards))])
