"""The ``placebench`` command line.

Subcommands:

- ``placebench match ALGORITHM DB_DIR QUERY_DIR -o matches.csv``: match every query image to the
  database with any registered algorithm and write ``query_index,matched_db_index,score``.
- ``placebench evaluate DB_DIR QUERY_DIR --ground-truth FILE --adapters sad,hog -o report/``: the
  workflow's full report of one pair of folders (:mod:`placebench.quick`).
- ``placebench describe ADAPTER FRAMES -o DIR --side SIDE.parquet full,x8-56 ...``: an adapter's
  features of a traversal's frames through column windows (the workflow's describe job,
  :mod:`placebench.adapters.features`); ``placebench fit ADAPTER TRAINING... -o DIR``: its fit on training
  frames (the fit job, :mod:`placebench.adapters.fit`).
- ``placebench export-views BENCHMARK --data DIR -o views/``: every case's and view's images
  (:mod:`placebench.adapters.exportviews`).
- ``placebench export BENCHMARK.yaml -o BUNDLE`` and ``placebench publish BUNDLE... -o site/``:
  results bundles and the leaderboard site built from them (docs/site.md).
- the workflow's other stages, one per rule (``embedded-dataset``, ``frames``, ``positions``,
  ``case``, ``tile-plan``, ``tile``, ``adapter``, ``evaluate-case``, ``collect-metrics``,
  ``report``, ``route-map``, ``loop-closure``, ``costs``: :mod:`placebench.stages`).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from placebench.errors import AdapterError, InputError
from placebench.stages import add_stage_commands, limit_threads, run_stage

if TYPE_CHECKING:
    from placebench.adapters import Matcher, Matches

# Only what the chosen subcommand needs is imported, inside it: `placebench --help` starts fast.

#: Frame orders of an image folder (placebench.data.images.ORDERS, restated to keep the import lazy).
ORDERS = ("number", "name")

PROG = "placebench"

#: Options of ``match`` that set a parameter: option destination -> (parameter name, help).
PARAMETER_OPTIONS = {
    "patch_size": ("patch_size", "side of the patch-normalisation tiles (default 8)"),
    "R": ("R", "contrast window: each database row is normalised over rows i-R/2 .. i+R/2 (even; default 10)"),
    "ds": ("ds", "sequence length: the search uses ds+1 query frames (default 10; odd values are rounded up to even)"),
    "vmin": ("vmin", "slowest trajectory velocity, database frames per query frame (default 0.8)"),
    "vmax": ("vmax", "fastest trajectory velocity (default 1.2); velocities are (vmin*ds : vmax*ds)/ds"),
    "Rwindow": ("Rwindow", "window around the best match excluded for the uniqueness ratio (even; default 10)"),
    "contrast_enhancement": ("contrast_enhancement", "local contrast enhancement of the difference matrix (default on)"),
    "patch_normalisation": ("patch_normalisation", "patch normalisation of the images (default on)"),
    "flat_tiles_to_127": (
        "flat_tiles_to_127",
        "improvement: tiles of zero variance become 127 instead of the original's 0 (default off)",
    ),
    "velocity_corrected_match": (
        "velocity_corrected_match",
        "improvement: report the frame the best trajectory visits at the query instead of start + ds/2 (default off)",
    ),
}


class CommandError(Exception):
    """A bad option value: reported as one line, exit code 2."""


def parse_crop(text: str) -> tuple[int, int, int, int]:
    """``"x1,y1,x2,y2"`` -> four integers (1-based, inclusive)."""
    parts = text.split(",")
    try:
        values = tuple(int(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 4:
        raise argparse.ArgumentTypeError(f"a crop is four integers x1,y1,x2,y2, got {text!r}")
    return values  # type: ignore[return-value]


def parse_assignment(text: str) -> tuple[str, str]:
    """``"NAME=VALUE"`` -> (NAME, VALUE)."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return name.strip(), value.strip()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description="Reproducible benchmarks for visual place recognition.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    match = commands.add_parser(
        "match",
        help="match every query image to a database image",
        description=(
            "Match every image of QUERY_DIR to an image of DB_DIR and write one row per query: "
            "query_index,matched_db_index,score. Indices are 0-based positions in file-name order; "
            "matched_db_index and score are NaN where the algorithm makes no match (SeqSLAM leaves the "
            "first and last ds/2 queries unmatched). The score is lower for more confident matches "
            "(SeqSLAM: the uniqueness ratio). Images are PNG or JPEG, grey or RGB (converted with "
            "rgb2gray's weights), of any size (resized to 64x32 with FFmpeg's bicubic scaler); all "
            "images of one folder must have the same size."
        ),
        epilog=(
            "Parameter options apply to the algorithm that has the parameter; for seq(<adapter>) the "
            "sequence parameters go to the sequence search and the others to the inner adapter. "
            "Environment: PLACEBENCH_KERNEL=auto|scalar|avx2|avx512bw|neon forces a kernel path, "
            "PLACEBENCH_THREADS sets the number of threads. Example: placebench match seqslam "
            "summer/ winter/ -o matches.csv"
        ),
    )
    match.add_argument("algorithm", metavar="ALGORITHM", help="a variant name (e.g. seqslam, seqslam-ds20, sad) or seq(<variant>), e.g. seq(sad)")
    match.add_argument("db_dir", metavar="DB_DIR", type=Path, help="folder of database (reference) images")
    match.add_argument("query_dir", metavar="QUERY_DIR", type=Path, help="folder of query images")
    match.add_argument("-o", "--output", required=True, type=Path, metavar="CSV", help="output CSV file (written atomically)")
    crop_help = "crop x1,y1,x2,y2 of the {} images after the resize to 64x32: 1-based, inclusive (OpenSeqSLAM's convention)"
    match.add_argument("--db-crop", type=parse_crop, metavar="x1,y1,x2,y2", help=crop_help.format("database"))
    match.add_argument("--query-crop", type=parse_crop, metavar="x1,y1,x2,y2", help=crop_help.format("query"))
    match.add_argument("--order", choices=ORDERS, default="number",
                       help="frame order of each folder: by the number in each file name (default; a name without "
                            "a number, or a number used twice, is an error) or by file name")
    match.add_argument("--patch-size", dest="patch_size", type=int, metavar="N", help=PARAMETER_OPTIONS["patch_size"][1])
    match.add_argument("--R", "--contrast-window", dest="R", type=int, metavar="N", help=PARAMETER_OPTIONS["R"][1])
    match.add_argument("--ds", type=int, metavar="N", help=PARAMETER_OPTIONS["ds"][1])
    match.add_argument("--vmin", type=float, metavar="V", help=PARAMETER_OPTIONS["vmin"][1])
    match.add_argument("--vmax", type=float, metavar="V", help=PARAMETER_OPTIONS["vmax"][1])
    match.add_argument("--rwindow", dest="Rwindow", type=int, metavar="N", help=PARAMETER_OPTIONS["Rwindow"][1])
    for dest in ("contrast_enhancement", "patch_normalisation", "flat_tiles_to_127", "velocity_corrected_match"):
        match.add_argument(
            "--" + dest.replace("_", "-"), dest=dest, action=argparse.BooleanOptionalAction, help=PARAMETER_OPTIONS[dest][1]
        )
    match.add_argument(
        "--set",
        dest="assignments",
        action="append",
        type=parse_assignment,
        default=[],
        metavar="NAME=VALUE",
        help="set any other parameter of the algorithm by its name (repeatable)",
    )
    convert = commands.add_parser(
        "convert-gt",
        help="convert a dataset's own ground-truth file into placebench's query_index,db_index CSV",
        description=(
            "Convert a ground-truth file in another project's format into a CSV with the header "
            "query_index,db_index (0-based positions in file-name order, one row per true pair), which "
            "benchmark definitions read with ground_truth: {kind: pairs, file: ...}. FORMAT 'corridor' reads "
            "the Corridor dataset's ground_truth_new.npy, a pickled array of [query_index, [reference "
            "indices]] rows, without running any code from the pickle."
        ),
    )
    convert.add_argument("format", metavar="FORMAT", choices=["corridor"], help="the input's format: corridor")
    convert.add_argument("source", metavar="FILE", type=Path, help="the ground-truth file to convert")
    convert.add_argument("-o", "--output", required=True, type=Path, metavar="CSV",
                         help="output CSV (written atomically)")
    convert.add_argument("--n-db", required=True, type=int, metavar="N", help="number of database (reference) images")
    convert.add_argument("--n-query", required=True, type=int, metavar="M", help="number of query images")
    add_describe_parser(commands)
    add_fit_parser(commands)
    add_pair_matrix_parser(commands)
    add_evaluate_parser(commands)
    add_export_views_parser(commands)
    add_site_commands(commands)
    add_stage_commands(commands)
    return parser


def add_describe_parser(commands) -> None:
    describe = commands.add_parser(
        "describe",
        help="write an adapter's features of a traversal's frames through column windows (the workflow's describe job)",
        description=(
            "Describe the frames of FRAMES (a traversal's frame table) seen through column windows with the "
            "describe stage of ADAPTER: each --window over every frame, each --side's windows over the frames "
            "that case side holds (its frame table, a selection of FRAMES' rows), every window once. Writes "
            "DIR/WINDOW.npy (the features), DIR/WINDOW.frames.npy (the frame index of each row) and "
            "DIR/WINDOW.json (their provenance), atomically. A window the adapter cannot match is written with "
            "no rows and the reason in its provenance."
        ),
    )
    describe.add_argument("adapter", metavar="ADAPTER", help="a variant that declares a describe stage, e.g. hog")
    describe.add_argument("frames", metavar="FRAMES", type=Path, help="frame table (Parquet) of one traversal")
    describe.add_argument("-o", "--out", required=True, type=Path, metavar="DIR", help="folder of the features")
    describe.add_argument("--window", action="append", default=[], metavar="WINDOW",
                          help="columns to keep over every frame: full or xL-R for columns L..R-1 (0-based); repeatable")
    describe.add_argument("--side", action="append", nargs=2, default=[], metavar=("SIDE", "WINDOWS"),
                          help="a case side's frame table and the comma-separated windows it sees; repeatable")
    describe.add_argument("--columns-of", type=int, metavar="WIDTH",
                          help="the width of the frames the windows' columns count (default: FRAMES' width); frames "
                               "of another width are cut at the same places, scaled")
    describe.add_argument("--model", type=Path, metavar="MODEL_DIR",
                          help="the model the adapter's fit job wrote (for an adapter that declares a fit stage)")
    describe.add_argument("--threads", type=int, metavar="N",
                          help="threads of BLAS, OpenMP and OpenCV (default: theirs); an adapter whose results depend "
                               "on its thread count fixes that count in its parameters")
    describe.add_argument("--select", metavar="BY:STEP:RESIDUES",
                          help="describe each --window over these frames only: the rows whose frame index (by=frame) "
                               "or position (by=position) modulo STEP is one of the comma-separated RESIDUES")


def run_describe(args: argparse.Namespace) -> int:
    limit_threads(args.threads)
    from placebench.adapters.features import FrameSelection, describe_frames

    sides = [(Path(side), [w for w in windows.split(",") if w]) for side, windows in args.side]
    if not args.window and not sides:
        raise CommandError("give at least one --window or --side")
    try:
        select = None if args.select is None else FrameSelection.parse(args.select)
    except ValueError as exc:
        raise CommandError(f"--select: {exc}") from None
    describe_frames(args.adapter, args.frames, out=args.out, windows=args.window, sides=sides, model=args.model,
                    columns_of=args.columns_of, select=select)
    print(f"{PROG} describe: features of {args.frames} written to {args.out}")
    return 0


def add_fit_parser(commands) -> None:
    fit = commands.add_parser(
        "fit",
        help="fit an adapter on training frames and write its model (the workflow's fit job)",
        description=(
            "Run the fit stage of ADAPTER on the frames of the TRAINING frame tables (in that order) and write "
            "what it learned into DIR: one NAME.npy per array and model.json, its provenance (the training "
            "frames and their SHA-256), atomically."
        ),
    )
    fit.add_argument("adapter", metavar="ADAPTER", help="a variant that declares a fit stage")
    fit.add_argument("training", metavar="TRAINING", type=Path, nargs="+", help="frame tables of the training data")
    fit.add_argument("-o", "--out", required=True, type=Path, metavar="DIR", help="folder of the model")
    fit.add_argument("--places", type=Path, metavar="DEFINITION",
                     help="for an adapter whose fit learns which training frames show the same place: the benchmark "
                          "definition whose ground truth says so (by position: give --positions; frame-synchronised: "
                          "the frame tables' source frame numbers)")
    fit.add_argument("--positions", type=Path, nargs="+", default=[], metavar="POSITIONS",
                     help="the positions tables of the TRAINING frames, in the same order (ground truth by position)")
    fit.add_argument("--threads", type=int, metavar="N",
                     help="threads of BLAS, OpenMP and OpenCV (default: theirs); an adapter whose results depend on "
                          "its thread count fixes that count in its parameters")


def run_fit(args: argparse.Namespace) -> int:
    limit_threads(args.threads)
    from placebench.adapters.fit import fit_adapter

    fit_adapter(args.adapter, args.training, out=args.out, places_from=args.places, positions=args.positions)
    print(f"{PROG} fit: model of {args.adapter} written to {args.out}")
    return 0


def add_pair_matrix_parser(commands) -> None:
    matrix = commands.add_parser(
        "pair-matrix",
        help="draw the distance matrices of a case from its features (the workflow's pair-matrix job)",
        description=(
            "For each --matrix, compare every database frame with every query frame by the compare stage of "
            "ADAPTER, from the full-image features its describe jobs wrote of the case's traversals "
            "(DB_FEATURES/full.npy, QUERY_FEATURES/full.npy; the rows of the frames of the case sides DB and "
            "QUERY), mean-pooled to at most 400 x 400 cells, with the ground truth's reference match of each "
            "query drawn over it; write the picture to PNG atomically."
        ),
    )
    matrix.add_argument("gt", metavar="GT", type=Path, help="the case's ground truth (gt.parquet)")
    matrix.add_argument("--frames", nargs=2, required=True, type=Path, metavar=("DB", "QUERY"),
                        help="the frame tables of the case's database and query sides")
    matrix.add_argument("--matrix", nargs=5, action="append", required=True,
                        metavar=("ADAPTER", "DB_FEATURES", "QUERY_FEATURES", "PNG", "TITLE"),
                        help="a variant that declares its stages (e.g. hog), the features folders of the "
                             "database and query traversals, the picture and its title; repeatable")


def run_pair_matrix(args: argparse.Namespace) -> int:
    from placebench.reporting.pairmatrix import pair_matrix_figures

    pair_matrix_figures(args.gt, frames=tuple(args.frames), matrices=[tuple(m) for m in args.matrix])
    print(f"{PROG} pair-matrix: {', '.join(m[3] for m in args.matrix)} written")
    return 0


def add_export_views_parser(commands) -> None:
    export = commands.add_parser(
        "export-views",
        help="write the images of every case and view of a benchmark, for a method run elsewhere",
        description=(
            "Write, for every case and every view of the viewpoint test, the grey frames the adapters see as "
            "OUT/{protocol}/{pair}/{view}/{db,query}/NNNNN.png, with OUT/manifest.csv naming the descriptor file "
            "of each image set (read by the precomputed adapter) and OUT/matches.csv the matches file of each "
            "case and view (read by the precomputed-matches adapter)."
        ),
    )
    export.add_argument("benchmark", metavar="BENCHMARK", type=Path, help="benchmark definition (YAML)")
    export.add_argument("--data", required=True, type=Path, metavar="DIR", help="the dataset's folder")
    export.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="output folder")


def run_export_views(args: argparse.Namespace) -> int:
    from placebench.adapters.exportviews import export_views

    manifest = export_views(args.benchmark, data_dir=args.data, out=args.output)
    print(f"{PROG} export-views: {len(manifest)} image sets written to {args.output}")
    return 0


def add_evaluate_parser(commands) -> None:
    evaluate = commands.add_parser(
        "evaluate",
        help="a full report of one database/query pair of image folders, without a benchmark definition",
        description=(
            "Evaluate adapters on DB_DIR against QUERY_DIR with the workflow's own rules (every view of the "
            "viewpoint test, intervals, report) and write report.md, report.html and tables/ to the output "
            "folder. Ground truth is a file (format from its suffix: .csv pairs, .npy VPR-Bench, .npz the VPR "
            "tutorial's GT.npz, or --ground-truth-format) or, for frame-synchronised folders, --frame-sync K."
        ),
    )
    evaluate.add_argument("db_dir", metavar="DB_DIR", type=Path, help="folder of database (reference) images")
    evaluate.add_argument("query_dir", metavar="QUERY_DIR", type=Path, help="folder of query images")
    truth = evaluate.add_mutually_exclusive_group(required=True)
    truth.add_argument("--ground-truth", type=Path, metavar="FILE", help="ground-truth file")
    truth.add_argument("--frame-sync", type=int, metavar="K",
                       help="frame-synchronised folders: query i matches database frames within +-K frame numbers")
    evaluate.add_argument("--ground-truth-format", choices=["csv", "corridor-npy", "vpr-bench", "vpr-tutorial"])
    evaluate.add_argument("--out-of-range", choices=["refuse", "clip"], default="refuse",
                          help="vpr-bench: refuse (default) or drop, with a counted warning, reference indices "
                               "outside the database")
    evaluate.add_argument("--adapters", required=True, metavar="LIST",
                          help="comma-separated adapter variants, e.g. sad,hog,seq(hog)")
    evaluate.add_argument("--order", choices=ORDERS, default="number", help="frame order of each folder")
    evaluate.add_argument("-j", "--cores", type=int, default=1, help="cores for the workflow (default 1)")
    evaluate.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="report folder")


def run_evaluate(args: argparse.Namespace) -> int:
    from placebench.quick import evaluate_pair, ground_truth_spec

    adapters = [name.strip() for name in args.adapters.split(",") if name.strip()]
    if not adapters:
        raise CommandError("--adapters names no adapter")
    if args.frame_sync is not None and args.frame_sync < 0:
        raise CommandError(f"--frame-sync must be a non-negative integer, got {args.frame_sync}")
    truth = ground_truth_spec(ground_truth=args.ground_truth, fmt=args.ground_truth_format,
                              tolerance_frames=args.frame_sync, out_of_range=args.out_of_range)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = evaluate_pair(args.db_dir, args.query_dir, ground_truth=truth, adapters=adapters, out=args.output,
                            cores=args.cores, order=args.order)
    for warning in caught:
        print(f"{PROG} evaluate: warning: {warning.message}", file=sys.stderr)
    print(f"{PROG} evaluate: report written to {out / 'report.md'}")
    return 0


def add_site_commands(commands) -> None:
    export = commands.add_parser(
        "export", help="write the results bundle of a benchmark's workflow run",
        description="Write one self-describing results bundle (a folder: bundle.json with the schema version, "
                    "definition, checksums and provenance, and the metrics, curves and per-query tables) of a "
                    "benchmark run by the workflow in PROJECT.")
    export.add_argument("definition", metavar="BENCHMARK.yaml", type=Path, help="the benchmark definition")
    export.add_argument("--project", type=Path, default=Path("."), metavar="DIR",
                        help="the workflow's folder holding results/ and reports/ (default: .)")
    export.add_argument("--reports", default="reports", metavar="DIR", help="its reports folder (default: reports)")
    export.add_argument("--data", type=Path, metavar="DIR",
                        help="the dataset's folder: leave out the optional traversals absent there, as the workflow does")
    export.add_argument("-o", "--output", required=True, type=Path, metavar="BUNDLE", help="the bundle folder to write")
    publish = commands.add_parser(
        "publish", help="build the leaderboard site from results bundles",
        description="Validate every bundle against the bundle schema, merge the bundles of each benchmark (refused "
                    "when their dataset checksums, ground truth or protocol definitions differ) and build the "
                    "static site.")
    publish.add_argument("bundles", metavar="BUNDLE", nargs="+", type=Path, help="results bundle folders")
    publish.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="the site folder (replaced)")


def run_export(args: argparse.Namespace) -> int:
    from placebench.pipeline import export_run
    from placebench.protocols.benchmark import load_benchmark, present_traversals

    bench = load_benchmark(args.definition)
    if args.data is not None:
        bench = present_traversals(bench, args.data)[0]
    export_run(bench, project=args.project, reports=args.reports, out=args.output)
    print(f"{PROG} export: bundle of {bench.name!r} written to {args.output}")
    return 0


def run_publish(args: argparse.Namespace) -> int:
    from placebench.reporting.site import build_site

    build_site(args.bundles, args.output)
    print(f"{PROG} publish: site of {len(args.bundles)} bundle(s) written to {args.output}/index.html")
    return 0


def run_convert(args: argparse.Namespace) -> int:
    from placebench.truth.gtfiles import read_corridor_npy, write_pairs_csv

    gt = read_corridor_npy(args.source, n_db=args.n_db, n_query=args.n_query)
    write_pairs_csv(gt, args.output)
    print(f"{PROG} convert-gt: {len(gt)} pairs for {int(gt.has_true_match().sum())} of {gt.n_query} queries, "
          f"written to {args.output}")
    return 0


def _convert(value: str, field: dataclasses.Field) -> Any:
    kind = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", str(field.type))
    try:
        if kind == "bool":
            lowered = value.lower()
            if lowered not in ("true", "false", "1", "0", "yes", "no", "on", "off"):
                raise ValueError(value)
            return lowered in ("true", "1", "yes", "on")
        if kind == "int":
            return int(value)
        if kind == "float":
            return float(value)
    except ValueError:
        raise CommandError(f"--set {field.name}={value}: not a valid {kind}") from None
    return value


def _field_names(params: Any) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(params)}


def configure(adapter: Matcher, overrides: dict[str, Any], texts: dict[str, str]) -> Matcher:
    """A new adapter with ``overrides`` applied where its parameters (or, for seq(...), the inner
    adapter's) have them; ``texts`` holds raw ``--set`` values to convert by field type."""
    from placebench.adapters.sequence import SequenceMatcher

    if isinstance(adapter, SequenceMatcher):
        outer_fields, inner_fields = _field_names(adapter.params), _field_names(adapter.inner.params)
    else:
        outer_fields, inner_fields = _field_names(adapter.params), {}
    outer: dict[str, Any] = {}
    inner: dict[str, Any] = {}
    for name, value in {**overrides, **texts}.items():
        if name in outer_fields:
            outer[name] = _convert(value, outer_fields[name]) if name in texts else value
        elif name in inner_fields:
            inner[name] = _convert(value, inner_fields[name]) if name in texts else value
        else:
            known = sorted({*outer_fields, *inner_fields})
            raise CommandError(f"{adapter.name} has no parameter {name!r} (its parameters: {', '.join(known)})")
    if isinstance(adapter, SequenceMatcher):
        new_inner = type(adapter.inner)(dataclasses.replace(adapter.inner.params, **inner))
        return SequenceMatcher(new_inner, dataclasses.replace(adapter.params, **outer))
    return type(adapter)(dataclasses.replace(adapter.params, **outer))


def validate(adapter: Matcher) -> None:
    """Check the parameters before any image is read (the adapter's own check); CommandError."""
    try:
        adapter.check_parameters()
    except ValueError as exc:
        raise CommandError(str(exc)) from None


def matches_csv(matches: Matches) -> str:
    """``query_index,matched_db_index,score`` lines; NaN where there is no match."""
    import numpy as np

    lines = ["query_index,matched_db_index,score"]
    for query, (index, score) in enumerate(zip(matches.matched_db_index, matches.score)):
        if index < 0:
            lines.append(f"{query},NaN,NaN")
        else:
            lines.append(f"{query},{int(index)},{'NaN' if np.isnan(score) else repr(float(score))}")
    return "\n".join(lines) + "\n"


def minimum_frames(adapter: Matcher) -> int:
    """The fewest images a folder must hold: ds + 1 for a sequence search, else 1."""
    from placebench.adapters import DescriptorAdapter, SequenceSearch

    search = adapter.search if isinstance(adapter, DescriptorAdapter) else None
    if not isinstance(search, SequenceSearch):
        return 1
    ds = int(search.params.ds)
    return ds + ds % 2 + 1


def run_match(args: argparse.Namespace) -> int:
    import numpy as np

    from placebench.adapters.registry import UnknownAdapterError, make_adapter
    from placebench.adapters.seqslam.kernels import run_parallel
    from placebench.adapters.validation import check_matches, guard, read_only
    from placebench.atomic import write_text
    from placebench.data.images import read_image_folder

    try:
        adapter = make_adapter(args.algorithm)
    except UnknownAdapterError as exc:
        raise CommandError(str(exc)) from None
    overrides = {dest: getattr(args, dest) for dest in PARAMETER_OPTIONS if getattr(args, dest) is not None}
    adapter = configure(adapter, overrides, dict(args.assignments))
    validate(adapter)
    # Decoding releases the GIL: the two folders are read at once (the database's error first).
    db, query = run_parallel(lambda folder, crop: read_image_folder(folder, crop=crop, order=args.order),
                             [(args.db_dir, args.db_crop), (args.query_dir, args.query_crop)])
    if db.images.shape[1:] != query.images.shape[1:]:
        h, w = query.images.shape[1:]
        raise InputError(
            args.query_dir,
            f"query images are {w}x{h} after cropping but database images are {db.width}x{db.height}",
        )
    needed = minimum_frames(adapter)
    for table, folder in ((db, args.db_dir), (query, args.query_dir)):
        if len(table) < needed:
            raise InputError(folder, f"has {len(table)} images; {adapter.name} needs at least ds + 1 = {needed}")
    with warnings.catch_warnings(record=True) as caught, guard(args.algorithm):
        warnings.simplefilter("always")
        matches = adapter.match(read_only(db.images), read_only(query.images))
        check_matches(matches, n_db=len(db), n_query=len(query))
    for warning in caught:
        print(f"{PROG} match: warning: {warning.message}", file=sys.stderr)
    write_text(matches_csv(matches), args.output)
    matched = int(np.sum(matches.matched_db_index >= 0))
    print(f"{PROG} match: {len(matches)} queries, {matched} matched, written to {args.output}")
    return 0


#: Options whose value may start with "-" (a crop's x1 can be negative, and is then refused with a
#: message saying why, not taken for another option).
VALUE_OPTIONS = ("--db-crop", "--query-crop")


def join_option_values(argv: list[str]) -> list[str]:
    """``["--db-crop", "-5,1,64,32"]`` -> ``["--db-crop=-5,1,64,32"]`` for :data:`VALUE_OPTIONS`."""
    joined: list[str] = []
    words = iter(argv)
    for word in words:
        if word in VALUE_OPTIONS:
            value = next(words, None)
            joined.append(word if value is None else f"{word}={value}")
        else:
            joined.append(word)
    return joined


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(join_option_values(sys.argv[1:] if argv is None else list(argv)))
    try:
        if args.command == "match":
            return run_match(args)
        if args.command == "convert-gt":
            return run_convert(args)
        if args.command == "describe":
            return run_describe(args)
        if args.command == "fit":
            return run_fit(args)
        if args.command == "pair-matrix":
            return run_pair_matrix(args)
        if args.command == "evaluate":
            return run_evaluate(args)
        if args.command == "export-views":
            return run_export_views(args)
        if args.command in ("export", "publish"):
            return (run_export if args.command == "export" else run_publish)(args)
        if hasattr(args, "stage"):
            return run_stage(args)
    except (InputError, AdapterError) as exc:
        print(f"{PROG} {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except CommandError as exc:
        print(f"{PROG} {args.command}: error: {exc}", file=sys.stderr)
        return 2
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
