"""The workflow's stages as ``placebench`` subcommands: every rule of the workflow runs one of them.

Each stage reads files and writes files (atomically, through :mod:`placebench.pipeline` and the
modules it calls), and names everything on its command line: Snakemake passes the inputs and
outputs it tracks, nothing else. A stage that needs the benchmark reads its definition file and
the dataset's folder (``DEFINITION --data DIR``) and restricts it to the traversals present there,
as the workflow does when it builds its jobs. Only ``argparse`` is imported here; each stage
imports what it needs when it runs, so that ``placebench --help`` starts fast.

A bad input is reported as one line naming the file (exit status 1) and no output is written.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from placebench.errors import InputError


def add_stage_commands(commands) -> None:
    """Add every stage's subcommand to the ``placebench`` subparsers ``commands``."""
    for add in (_embedded_dataset, _frames, _positions, _case, _tile_plan, _tile, _adapter, _evaluate_case,
                _collect_metrics, _report, _route_map, _loop_closure, _example_matches, _costs):
        add(commands)


def run_stage(args: argparse.Namespace) -> int:
    """Run the stage chosen on the command line after checking that its input files exist."""
    for name in args.inputs:
        value = getattr(args, name)
        for path in value if isinstance(value, list) else [value]:
            if path is not None and not Path(path).exists():
                raise InputError(path, f"does not exist (an input of the {args.command} stage)")
    message = args.stage(args)
    print(f"placebench {args.command}: {message}")
    return 0


def _stage(commands, name: str, run, *, help: str, description: str, inputs: tuple[str, ...] = ()):
    parser = commands.add_parser(name, help=help, description=description)
    parser.set_defaults(stage=run, inputs=inputs)
    return parser


def _definition_arguments(parser) -> None:
    parser.add_argument("definition", metavar="DEFINITION", type=Path, help="the benchmark definition (YAML)")
    parser.add_argument("--data", required=True, type=Path, metavar="DIR", help="the dataset's folder")


def load_stage_benchmark(definition: str | Path, data: str | Path):
    """The benchmark of ``definition`` with the traversals whose data is present under ``data``
    (:func:`placebench.protocols.benchmark.present_traversals`), as the workflow builds its jobs from it."""
    from placebench.protocols.benchmark import load_benchmark, present_traversals

    return present_traversals(load_benchmark(definition), data)[0]


def _traversal(bench, name: str) -> dict:
    if name not in bench.traversals:
        raise InputError(bench.source, f"has no traversal {name!r} (its traversals: {', '.join(bench.traversals)})")
    return bench.traversals[name]


def _named_paths(texts: list[str], *, option: str) -> dict[str, str]:
    """``["name=path", ...]`` -> ``{name: path}`` in their order."""
    found = {}
    for text in texts:
        name, sep, path = text.partition("=")
        if not sep or not name or not path:
            raise argparse.ArgumentTypeError(f"{option} expects NAME=PATH, got {text!r}")
        found[name] = path
    return found


# -- the embedded dataset, frames, positions and cases ---------------------------------------------


def _embedded_dataset(commands) -> None:
    parser = _stage(commands, "embedded-dataset", _run_embedded_dataset,
                    help="render the embedded dataset (videos, GPS logs, dataset.json) into a folder",
                    description="Render the embedded route in its three conditions from SEED into OUT_DIR: "
                                "{summer,winter,dusk}.mp4, their GPS logs and dataset.json (datasets/embedded.md).")
    parser.add_argument("out_dir", metavar="OUT_DIR", type=Path, help="the dataset's folder")
    parser.add_argument("--seed", required=True, type=int, help="seed of the world and of every traversal")
    parser.add_argument("--duration-s", type=float, metavar="S",
                        help="keep only each traversal's first S seconds (default: the full route)")
    parser.add_argument("--workers", type=int, default=1, metavar="N",
                        help="render up to N conditions side by side, in processes (default 1; same files)")
    parser.add_argument("--training", action="store_true",
                        help="render the training traversal instead: another world (SEED + 1), training.mp4, its "
                             "GPS log and training.json")


def _run_embedded_dataset(args) -> str:
    from placebench.pipeline import generate_embedded

    if args.workers < 1:
        from placebench.cli import CommandError

        raise CommandError(f"--workers must be at least 1, got {args.workers}")
    generate_embedded(args.out_dir, seed=args.seed, duration_s=args.duration_s, workers=args.workers,
                      training=args.training)
    return f"embedded {'training traversal' if args.training else 'dataset'} written to {args.out_dir}"


def _frames(commands) -> None:
    parser = _stage(commands, "frames", _run_frames, help="extract one traversal's frames as a frame table",
                    description="Extract the frames of TRAVERSAL of the benchmark at RATE (e.g. 1fps or native) "
                                "with FFmpeg, or read its image folder, at the benchmark's frame size, and write "
                                "the frame table (Parquet).", inputs=("definition", "data"))
    _definition_arguments(parser)
    parser.add_argument("--traversal", required=True, help="the traversal's name in the definition")
    parser.add_argument("--rate", required=True, help="frame rate token: 1fps, 0.5fps, ... or native")
    parser.add_argument("--input", help="an input an adapter declares, e.g. 128x64-rgb (default: the "
                                        "benchmark's grey frames)")
    parser.add_argument("--select", metavar="BY:STEP:RESIDUES",
                        help="keep only these frames (an input's frames of an alternate-frame split): the rows whose "
                             "frame index (by=frame) or position (by=position) modulo STEP is one of RESIDUES")
    parser.add_argument("-o", "--out", required=True, type=Path, metavar="PARQUET", help="the frame table")


def _run_frames(args) -> str:
    from placebench.pipeline import extract_traversal

    from placebench.protocols.benchmark import load_benchmark

    bench = load_benchmark(args.definition)
    try:
        _spec, dataset = bench.traversal_source(args.traversal)
    except KeyError:
        _traversal(bench, args.traversal)  # raises, naming the definition
    if dataset == bench.dataset:  # a training traversal of another dataset is read from that dataset's --data
        bench = load_stage_benchmark(args.definition, args.data)
        _traversal(bench, args.traversal)
    select = None
    if args.select is not None:
        from placebench.adapters.features import FrameSelection
        from placebench.cli import CommandError

        try:
            select = FrameSelection.parse(args.select)
        except ValueError as exc:
            raise CommandError(f"--select: {exc}") from None
    extract_traversal(bench, args.traversal, args.rate, data_dir=args.data, out=args.out, input=args.input,
                      select=select)
    return f"{args.out} written"


def _positions(commands) -> None:
    parser = _stage(commands, "positions", _run_positions, help="interpolate a traversal's GPS log to its frames",
                    description="The latitude and longitude of every frame of FRAMES, interpolated from the "
                                "traversal's GPS log (NaN in gaps longer than the ground truth's max_gap_s); the "
                                "video's clock from the definition or the data card.",
                    inputs=("definition", "data", "frames", "gps", "card"))
    _definition_arguments(parser)
    parser.add_argument("--traversal", required=True, help="the traversal's name in the definition")
    parser.add_argument("--frames", required=True, type=Path, help="the traversal's frame table")
    parser.add_argument("--gps", required=True, type=Path, help="its GPS log")
    parser.add_argument("--card", type=Path, help="the data card holding its video clock (gps_clock_card)")
    parser.add_argument("-o", "--out", required=True, type=Path, metavar="PARQUET", help="the positions table")


def _run_positions(args) -> str:
    from placebench.pipeline import traversal_positions

    bench = load_stage_benchmark(args.definition, args.data)
    traversal_positions(args.traversal, _traversal(bench, args.traversal), frames=args.frames, gps=args.gps,
                        card=args.card, max_gap_s=bench.ground_truth["max_gap_s"], out=args.out)
    return f"{args.out} written"


CASE_INPUTS = ("db_frames", "query_frames", "db_positions", "query_positions", "gt_file", "db_images", "query_images")


def _case(commands) -> None:
    parser = _stage(commands, "case", _run_case, help="build one evaluation case with its ground truth",
                    description="Materialise case PAIR of PROTOCOL: its database and query frames and the hard "
                                "and soft ground truth between them (what each kind of ground truth needs: "
                                "positions, a pairs file or the UTM-named image folders).",
                    inputs=("definition", "data", *CASE_INPUTS))
    _definition_arguments(parser)
    parser.add_argument("--protocol", required=True)
    parser.add_argument("--pair", required=True)
    for name in CASE_INPUTS:
        parser.add_argument("--" + name.replace("_", "-"), type=Path, required=name.endswith("_frames"))
    for name in ("db", "query", "gt", "soft"):
        parser.add_argument(f"--out-{name}", required=True, type=Path, metavar="PARQUET")


def _run_case(args) -> str:
    from placebench.pipeline import build_case

    bench = load_stage_benchmark(args.definition, args.data)
    try:
        case = bench.case(args.protocol, args.pair)
    except KeyError:
        raise InputError(args.definition, f"has no case {args.pair!r} in protocol {args.protocol!r}") from None
    build_case(bench, case, **{name: getattr(args, name) for name in CASE_INPUTS},
               out_db=args.out_db, out_query=args.out_query, out_gt=args.out_gt, out_soft=args.out_soft)
    return f"case {args.protocol}/{args.pair} written"


# -- tiles and adapter runs ------------------------------------------------------------------------


def _tile_plan(commands) -> None:
    parser = _stage(commands, "tile-plan", _run_tile_plan, help="write the tile plan of a case",
                    description="Cut the case of DB and QUERY (frame tables) into blocks of SIZE database by SIZE "
                                "query frames and write the plan (JSON).", inputs=("db", "query"))
    parser.add_argument("db", metavar="DB", type=Path, help="the case's database frames")
    parser.add_argument("query", metavar="QUERY", type=Path, help="the case's query frames")
    parser.add_argument("--size", required=True, type=int, help="frames per block")
    parser.add_argument("-o", "--out", required=True, type=Path, metavar="PLAN")


def _run_tile_plan(args) -> str:
    from placebench.adapters.tiles import write_tile_plan

    write_tile_plan(args.db, args.query, size=args.size, out=args.out)
    return f"{args.out} written"


def _tile(commands) -> None:
    parser = _stage(commands, "tile", _run_tile, help="compute one tile of a case for every view",
                    description="Compare one block of database frames with one block of query frames by the "
                                "compare stage of ADAPTER, for every view, from the case's features; write the "
                                "distances (.npy, views x rows x columns).", inputs=("plan", "features", "frames"))
    parser.add_argument("adapter", metavar="ADAPTER", help="a variant that declares its stages, e.g. hog")
    parser.add_argument("plan", metavar="PLAN", type=Path, help="the case's tile plan")
    parser.add_argument("--features", nargs=2, required=True, type=Path, metavar=("DB_DIR", "QUERY_DIR"),
                        help="the features folders of the case's database and query traversals")
    parser.add_argument("--frames", nargs=2, required=True, type=Path, metavar=("DB", "QUERY"),
                        help="the frame tables of the case's database and query sides")
    parser.add_argument("--width", required=True, type=int, help="the width of the case's frames")
    parser.add_argument("--row", required=True, type=int)
    parser.add_argument("--col", required=True, type=int)
    parser.add_argument("-o", "--out", required=True, type=Path, metavar="TILE")
    parser.add_argument("--case", help="the case's name, for error messages")
    parser.add_argument("--view", action="append", default=[], metavar="NAME:DBWINDOW:QUERYWINDOW",
                        help="a view and its column windows ('full' or 'xL-R'), once per view in order "
                             "(default: the default views)")


def _run_tile(args) -> str:
    from placebench.adapters.tiles import parse_view_argument, run_tile
    from placebench.protocols.views import VIEWS

    run_tile(args.adapter, plan=args.plan, features=tuple(args.features), frames=tuple(args.frames), width=args.width,
             row=args.row, col=args.col, out=args.out, case=args.case,
             views=[parse_view_argument(text) or text for text in args.view] or VIEWS)
    return f"{args.out} written"


def _adapter(commands) -> None:
    parser = _stage(commands, "adapter", _run_adapter, help="run one adapter on a case, once per view",
                    description="Match every query frame of the case with ADAPTER in each view and write one "
                                "matches file per view. With --plan the adapter is tiled: its matches come from "
                                "the --tile files (in the plan's order) or, for a case of one tile, from the "
                                "case's --features folder.", inputs=("db", "query", "plan", "tile", "features"))
    parser.add_argument("adapter", metavar="ADAPTER", help="the adapter's variant, e.g. seqslam or seq(hog)")
    parser.add_argument("--db", required=True, type=Path, help="the case's database frames")
    parser.add_argument("--query", required=True, type=Path, help="the case's query frames")
    parser.add_argument("--view", action="append", required=True, metavar="NAME[:DBWINDOW:QUERYWINDOW]",
                        help="a view, a default view's name or its column windows ('full' or 'xL-R'); "
                             "repeatable, one --out each")
    parser.add_argument("-o", "--out", action="append", required=True, type=Path, metavar="PARQUET",
                        help="matches file of the view in the same position")
    parser.add_argument("--plan", type=Path, help="the case's tile plan (a tiled adapter)")
    parser.add_argument("--tile", nargs="+", action="extend", default=[], type=Path,
                        help="the case's tile files, in the plan's order")
    parser.add_argument("--features", nargs=2, type=Path, metavar=("DB_DIR", "QUERY_DIR"),
                        help="the features folders of the case's database and query traversals (a case of one "
                             "tile)")
    parser.add_argument("--case", help="the case's name, for error messages")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="threads of the compare and search (PLACEBENCH_THREADS; default: every CPU)")


#: What reads a process's thread count: placebench's kernels, BLAS, OpenMP and OpenCV.
THREAD_VARIABLES = ("PLACEBENCH_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")


def limit_threads(threads: int | None) -> None:
    """Let this process's libraries use ``threads`` threads (None: leave them be). Call it before
    numpy and OpenCV are imported: they read the count when they load."""
    if threads is None:
        return
    if threads < 1:
        from placebench.cli import CommandError

        raise CommandError(f"--threads must be at least 1, got {threads}")
    for name in THREAD_VARIABLES:
        os.environ[name] = str(threads)


def _run_adapter(args) -> str:
    limit_threads(args.threads)
    from placebench.adapters.tiles import parse_view_argument
    from placebench.adapters.run import run_adapter

    _pairs(args.view, args.out, what="view")
    specs = [parse_view_argument(text) for text in args.view]
    windows = {spec.name: spec for spec in specs if spec is not None}
    names = [spec.name if spec is not None else text for spec, text in zip(specs, args.view)]
    if windows and len(windows) != len(names):
        raise InputError(args.out[0], "either every --view gives its windows or none does")
    run_adapter(args.adapter, db=args.db, query=args.query, views=dict(zip(names, args.out)),
                windows=windows or None, plan=args.plan,
                tiles=args.tile or None, features=tuple(args.features) if args.features else None, case=args.case)
    return f"{args.adapter} on {args.case or args.query}: {len(args.view)} views written"


def _pairs(keys: list[str], outputs: list, *, what: str) -> None:
    if len(keys) != len(outputs) or len(set(keys)) != len(keys):
        from placebench.cli import CommandError

        raise CommandError(f"give one --out per --{what}, each {what} once (got {len(keys)} {what}s, "
                           f"{len(outputs)} outputs)")


# -- metrics, tables, report -----------------------------------------------------------------------


def _evaluate_case(commands) -> None:
    parser = _stage(commands, "evaluate-case", _run_evaluate_case,
                    help="the metrics of every adapter and view on one case",
                    description="Score every matches file of the case against its ground truth GT: one metrics "
                                "row per adapter and view, the precision-recall curves and the per-query outcomes "
                                "(with each query's conditions from --query).",
                    inputs=("gt", "query", "soft"))
    parser.add_argument("gt", metavar="GT", type=Path, help="the case's ground truth")
    parser.add_argument("--query", required=True, type=Path, help="the case's query frames")
    parser.add_argument("--soft", type=Path, help="the case's soft ground truth")
    parser.add_argument("--run", nargs=3, action="append", required=True, metavar=("ADAPTER", "VIEW", "MATCHES"),
                        help="an adapter variant, a view and its matches file; repeatable")
    parser.add_argument("--case", required=True, metavar="BENCHMARK/PROTOCOL/PAIR", help="the case's name")
    parser.add_argument("--out-metrics", required=True, type=Path)
    parser.add_argument("--out-curves", required=True, type=Path)
    parser.add_argument("--out-queries", required=True, type=Path)


def _run_evaluate_case(args) -> str:
    from placebench.adapters.registry import display_label, output_name
    from placebench.cli import CommandError
    from placebench.pipeline import evaluate

    parts = args.case.split("/")
    if len(parts) != 3 or not all(parts):
        raise CommandError(f"--case is BENCHMARK/PROTOCOL/PAIR, got {args.case!r}")
    for _, _, path in args.run:
        if not Path(path).exists():
            raise InputError(path, "does not exist (an input of the evaluate-case stage)")
    runs = [{"adapter": output_name(spec), "label": display_label(spec), "view": view, "path": path}
            for spec, view, path in args.run]
    evaluate(args.gt, runs=runs, labels=dict(zip(("benchmark", "protocol", "pair"), parts)),
             out_metrics=args.out_metrics, out_curves=args.out_curves, out_queries=args.out_queries,
             query=args.query, soft=args.soft)
    return f"metrics of {args.case} written"


def _collect_metrics(commands) -> None:
    parser = _stage(commands, "collect-metrics", _run_collect_metrics,
                    help="collect the per-case tables of a benchmark into its tables",
                    description="Concatenate the per-case metrics, curves and per-query tables in a fixed order "
                                "and write the benchmark's tables (metrics and curves as Parquet and CSV).",
                    inputs=("metrics", "curves", "queries"))
    for name in ("metrics", "curves", "queries"):
        parser.add_argument(f"--{name}", nargs="+", required=True, type=Path, help=f"per-case {name} tables")
    for name in ("metrics", "metrics_csv", "curves", "curves_csv", "queries"):
        parser.add_argument("--out-" + name.replace("_", "-"), required=True, type=Path)


def _run_collect_metrics(args) -> str:
    from placebench.pipeline import collect_tables

    collect_tables(args.metrics, args.curves, args.queries, out_metrics=args.out_metrics,
                   out_metrics_csv=args.out_metrics_csv, out_curves=args.out_curves,
                   out_curves_csv=args.out_curves_csv, out_queries=args.out_queries)
    return f"tables {args.out_metrics}, {args.out_curves}, {args.out_queries} written"


def _report(commands) -> None:
    parser = _stage(commands, "report", _run_report, help="render a benchmark's report",
                    description="Render the comparison report of the benchmark (report.md, report.html, the "
                                "leaderboard, the viewpoint test, figures and provenance) into OUT_DIR from its "
                                "tables, frame tables, loop-closure tables and route map.",
                    inputs=("definition", "data", "metrics", "curves", "queries", "frames", "loops", "route_counts",
                            "models"))
    _definition_arguments(parser)
    for name in ("metrics", "curves", "queries"):
        parser.add_argument(f"--{name}", required=True, type=Path, help=f"the benchmark's {name} table")
    parser.add_argument("--frames", nargs="*", default=[], type=Path, help="the frame tables the report names")
    parser.add_argument("--loops", nargs="*", default=[], type=Path, help="loop-closure tables")
    parser.add_argument("--route-log", action="append", default=[], metavar="NAME=PATH",
                        help="a GPS log of the route map; repeatable")
    parser.add_argument("--route-counts", type=Path, help="the route map's counts table")
    parser.add_argument("--models", nargs="*", default=[], type=Path, metavar="DIR",
                        help="the fit jobs' model folders of the learned components (their model.json)")
    parser.add_argument("-o", "--out-dir", required=True, type=Path, metavar="DIR", help="the report's folder")


def _run_report(args) -> str:
    from placebench.pipeline import make_report

    logs = _named_paths(args.route_log, option="--route-log")
    for path in logs.values():
        if not Path(path).exists():
            raise InputError(path, "does not exist (an input of the report stage)")
    if logs and args.route_counts is None:
        from placebench.cli import CommandError

        raise CommandError("--route-log needs --route-counts (the route map's counts table)")
    bench = load_stage_benchmark(args.definition, args.data)
    make_report(bench, metrics=args.metrics, curves=args.curves, queries=args.queries, frames=args.frames,
                loops=args.loops, route_logs=logs, route_counts=args.route_counts, out_dir=args.out_dir,
                models=args.models)
    return f"report written to {args.out_dir / 'report.md'}"


def _route_map(commands) -> None:
    parser = _stage(commands, "route-map", _run_route_map, help="draw a benchmark's route map",
                    description="Overlay the GPS logs of the benchmark's route map (PNG) and count each log's "
                                "defects (Parquet).", inputs=("definition", "data"))
    _definition_arguments(parser)
    parser.add_argument("--log", action="append", required=True, metavar="NAME=PATH", help="a GPS log; repeatable")
    parser.add_argument("--out-figure", required=True, type=Path, metavar="PNG")
    parser.add_argument("--out-counts", required=True, type=Path, metavar="PARQUET")


def _run_route_map(args) -> str:
    from placebench.pipeline import draw_route_map

    logs = _named_paths(args.log, option="--log")
    for path in logs.values():
        if not Path(path).exists():
            raise InputError(path, "does not exist (an input of the route-map stage)")
    bench = load_stage_benchmark(args.definition, args.data)
    draw_route_map(bench, logs, out_figure=args.out_figure, out_counts=args.out_counts)
    return f"{args.out_figure} and {args.out_counts} written"


def _loop_closure(commands) -> None:
    parser = _stage(commands, "loop-closure", _run_loop_closure, help="loop closure on a sequence of traversals",
                    description="The self-similarity picture of the sequence's frames by ADAPTER's describe and "
                                "compare stages, and its loop-closure metrics where the benchmark has place "
                                "ground truth; an adapter that fits is given its --model first.",
                    inputs=("definition", "data", "frames", "positions", "model"))
    _definition_arguments(parser)
    parser.add_argument("--sequence", required=True, help="the sequence's name")
    parser.add_argument("--adapter", required=True, help="the adapter's variant")
    parser.add_argument("--frames", nargs="+", required=True, type=Path,
                        help="the traversals' frame tables at the adapter's declared input, in order")
    parser.add_argument("--positions", nargs="*", default=[], type=Path, help="their positions tables")
    parser.add_argument("--model", type=Path, metavar="DIR", help="the fitted model (an adapter that fits)")
    parser.add_argument("--out-metrics", required=True, type=Path, metavar="PARQUET")
    parser.add_argument("--out-figure", required=True, type=Path, metavar="PNG")


def _run_loop_closure(args) -> str:
    from placebench.pipeline import loop_closure

    bench = load_stage_benchmark(args.definition, args.data)
    if not bench.loop_closure:
        raise InputError(args.definition, "has no loop_closure section")
    loop_closure(bench, args.sequence, args.adapter, frames=args.frames, positions=args.positions, model=args.model,
                 out_metrics=args.out_metrics, out_figure=args.out_figure)
    return f"{args.out_metrics} and {args.out_figure} written"


def _example_matches(commands) -> None:
    parser = _stage(commands, "example-matches", _run_example_matches,
                    help="draw example matches of an adapter on one case",
                    description="For a few queries of the case, chosen from its ground truth GT (correct and wrong "
                                "top-1 matches of ADAPTER's MATCHES on the full images, evenly spaced), draw the "
                                "query frame, the matched and the true database frame side by side, from the frame "
                                "tables of the case's traversals (--frames), to PNG (placebench.reporting.examples).",
                    inputs=("gt", "matches", "db", "query", "frames"))
    parser.add_argument("adapter", metavar="ADAPTER", help="the adapter's variant")
    parser.add_argument("gt", metavar="GT", type=Path, help="the case's ground truth")
    parser.add_argument("matches", metavar="MATCHES", type=Path, help="the adapter's matches on the full images")
    parser.add_argument("--db", required=True, type=Path, help="the case's database frames")
    parser.add_argument("--query", required=True, type=Path, help="the case's query frames")
    parser.add_argument("--frames", nargs=2, required=True, type=Path, metavar=("DB", "QUERY"),
                        help="the frame tables of the case's database and query traversals that the picture shows")
    parser.add_argument("--queries", type=int, default=4, help="queries to show (default 4)")
    parser.add_argument("--title", default="", help="the picture's title")
    parser.add_argument("-o", "--out", required=True, type=Path, metavar="PNG")


def _run_example_matches(args) -> str:
    from placebench.reporting.examples import example_figure

    if args.queries < 1:
        from placebench.cli import CommandError

        raise CommandError(f"--queries must be at least 1, got {args.queries}")
    example_figure(args.adapter, db=args.db, query=args.query, gt=args.gt, matches=args.matches,
                   frames=tuple(args.frames), queries=args.queries, out=args.out, title=args.title)
    return f"{args.out} written"


def _costs(commands) -> None:
    parser = _stage(commands, "costs", _run_costs, help="what each adapter's runs cost",
                    description="Write the cost record of the benchmark's adapters (JSON) from the Snakemake "
                                "benchmark files of their jobs (placebench.reporting.costs); RUNS is the JSON of "
                                "placebench.reporting.costs.measure_costs's runs.", inputs=("definition", "data"))
    _definition_arguments(parser)
    parser.add_argument("--runs", required=True, metavar="JSON", help="adapter output name -> its runs")
    parser.add_argument("--views", required=True, type=int, help="views every job computes")
    parser.add_argument("-o", "--out", required=True, type=Path, metavar="JSON")


def _run_costs(args) -> str:
    from placebench.reporting.costs import measure_costs

    try:
        runs = json.loads(args.runs)
    except ValueError as exc:
        from placebench.cli import CommandError

        raise CommandError(f"--runs is not JSON ({exc})") from None
    bench = load_stage_benchmark(args.definition, args.data)
    measure_costs(bench, runs=runs, views=args.views, out=args.out)
    return f"{args.out} written"
