"""The leaderboard site: static pages built from one or many results bundles.

``build_site(bundles, out)`` writes ``index.html`` (every benchmark, the adapters x benchmarks
matrix of AUC-PR with its interval) and a page per benchmark (sortable leaderboard filterable by
adapter family, with the cost each adapter's runs measured and the machine they ran on, the
viewpoint test, precision-recall curves, accuracy against cost, per-pair tables, experiments,
distance matrices and the route map where the benchmark has them, sample frames, example matches,
raw results, provenance). Links are relative and nothing is loaded from
another host; every string from a definition, a label or a bundle is escaped.
"""

from __future__ import annotations

import html
import json
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from placebench.atomic import atomic_path, write_text
from placebench.reporting.bundle import Bundle, merge_bundles, read_bundle
from placebench.reporting.site_assets import CSS, JS

#: Cost columns of the leaderboard: the cost record's key, its heading, its scale and its format.
COST_COLUMNS = {
    "encode_seconds_per_frame": ("encode time per frame (ms)", 1000.0, "{:.3g}"),
    "seconds_per_query": ("match time per query (ms)", 1000.0, "{:.3g}"),
    "peak_memory_mb": ("peak memory (MB)", 1.0, "{:.0f}"),
    "descriptor_bytes": ("descriptor bytes", 1.0, "{:.0f}"),
}
#: Cost columns of the fit stage, shown where an adapter of the leaderboard fits (a learned component).
FIT_COST_COLUMNS = {
    "fit_seconds": ("fit time (s)", 1.0, "{:.3g}"),
    "fit_peak_memory_mb": ("fit peak memory (MB)", 1.0, "{:.0f}"),
}
#: Costs the Pareto picture plots accuracy against.
PARETO_COSTS = ("encode_seconds_per_frame", "descriptor_bytes")
NOT_MEASURED = "not measured"


def e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _page(title: str, body: list[str], *, root: str = "") -> str:
    return "\n".join([
        "<!DOCTYPE html>",
        "<html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>{e(title)}</title><link rel='icon' href='data:,'>"
        f"<link rel='stylesheet' href='{root}site.css'></head><body>",
        f"<nav><a href='{root}index.html'>placebench leaderboard</a></nav>",
        f"<h1>{e(title)}</h1>",
        *body,
        f"<script src='{root}site.js'></script>",
        "</body></html>",
    ]) + "\n"


def _number(value, digits: int = 3) -> str:
    return "n/a" if value is None or pd.isna(value) else f"{value:.{digits}f}"


def _table(table: pd.DataFrame, *, table_id: str | None = None, sortable: bool = False,
           row_attrs: list[dict] | None = None, percent: bool = False, formats: dict | None = None,
           missing: dict | None = None) -> str:
    """An HTML table of ``table``: a column with ``<c> lo``/``<c> hi`` companions shows its interval;
    each numeric cell carries its value in ``data-v`` for sorting. ``formats`` gives a column's
    number format, ``missing`` the text of its missing values (else n/a)."""
    formats, missing = formats or {}, missing or {}
    from placebench.evaluation.stats import format_interval

    digits = (1, 1) if percent else (3, 2)
    columns = [c for c in table.columns if not (str(c).endswith(" lo") or str(c).endswith(" hi"))]
    numeric = {c: pd.api.types.is_numeric_dtype(table[c]) and not pd.api.types.is_bool_dtype(table[c])
               for c in columns}
    attrs = f" id='{e(table_id)}'" if table_id else ""
    classes = " class='sortable'" if sortable else ""
    head = "".join(f"<th class='{'num' if numeric[c] else 'text'}'>{e(c)}</th>" for c in columns)
    rows = []
    for i, (_, row) in enumerate(table.iterrows()):
        extra = "".join(f" {e(k)}='{e(v)}'" for k, v in (row_attrs[i] if row_attrs else {}).items())
        cells = []
        for c in columns:
            value = row[c]
            if numeric[c]:
                if pd.isna(value) and c in missing:
                    shown = missing[c]
                elif c in formats:
                    shown = formats[c].format(value)
                elif f"{c} lo" in table.columns:
                    shown = format_interval(value, row[f"{c} lo"], row[f"{c} hi"], digits=digits[0],
                                            interval_digits=digits[1])
                elif pd.api.types.is_integer_dtype(table[c]):
                    shown = str(int(value))
                else:
                    shown = _number(value, digits[0])
                sort_value = "" if pd.isna(value) else repr(float(value))
                cells.append(f"<td data-v='{e(sort_value)}'>{e(shown)}</td>")
            else:
                text = "" if value is None else str(value)
                shown = f"<code>{e(text)}</code>" if c == "command" else e(text)
                cells.append(f"<td class='text'>{shown}</td>")
        rows.append(f"<tr{extra}>{''.join(cells)}</tr>")
    return (f"<div class='scroll'><table{attrs}{classes}><thead><tr>{head}</tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table></div>")


def _merged(group: list[Bundle]) -> dict:
    """One benchmark's merged tables and descriptions; adapters keep the bundle (and machine) they came from."""
    first = group[0].meta
    adapters, origin = {}, {}
    for bundle in group:
        for name, spec in bundle.meta["adapters"].items():
            adapters[name] = spec
            origin[name] = bundle
    return {
        "meta": first,
        "adapters": adapters,
        "origin": origin,
        "metrics": pd.concat([b.metrics for b in group], ignore_index=True),
        "curves": pd.concat([b.curves for b in group], ignore_index=True),
        "queries": pd.concat([b.queries for b in group], ignore_index=True),
    }


def _regenerate(bench: dict, adapter: str, pairs: list[str], *, commit: str, definition: str) -> str:
    """The command that regenerates one leaderboard row's matches and tables at the bundle's commit."""
    from placebench.protocols.views import VIEWS

    protocol = bench["ranked_protocol"]
    pair_part = pairs[0] if len(pairs) == 1 else "{" + ",".join(pairs) + "}"
    view_part = "{" + ",".join(bench.get("views", {}).get("run", VIEWS)) + "}"
    return (f"git checkout {commit.removesuffix('-dirty')} && snakemake -j2 --config "
            f"'benchmarks=[\"{definition}\"]' -- results/matches/{bench['name']}/{protocol}/{pair_part}/{adapter}/"
            f"{view_part}.parquet results/tables/{bench['name']}/metrics.parquet")


def _machine(spec: dict) -> str:
    return f"{spec.get('machine', '')}, {spec.get('cpus', '?')} CPUs, {spec.get('platform', '')}"


def _first_sentence(text: str) -> str:
    text = " ".join(text.split())
    head, dot, _ = text.partition(". ")
    return head + ("." if dot else "")


def _frames_section(merged: dict, out: Path) -> list[str]:
    parts = []
    for bundle in merged["origin"].values():
        samples = bundle.meta.get("samples", {})
        if not samples:
            continue
        parts.append("<h2>What the traversals look like</h2><p class='note'>Frames sampled evenly along each "
                     "traversal, as the adapters see them (grey, at the benchmark's size).</p>")
        for traversal, images in sorted(samples.items()):
            figures = "".join(f"<figure><img src='{e(_copy(bundle, name, out))}' alt='{e(traversal)} frame'>"
                              f"<figcaption>{e(Path(name).stem)}</figcaption></figure>" for name in images)
            parts.append(f"<h3>{e(traversal)}</h3><div class='frames'>{figures}</div>")
        break
    return parts


def _copy(bundle: Bundle, name: str, out: Path, *, folder: str = "frames") -> str:
    """Copy one of the bundle's images into the page's ``folder``; the relative path to it."""
    target = out / folder / Path(name).name
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(bundle.path / name, target)
    return f"{folder}/{target.name}"


def _figures_section(merged: dict, out: Path) -> list[str]:
    """The cases' and the loop-closure distance matrices and the route map, from the bundles that have them."""
    pairs, matrices, route = {}, {}, None
    for bundle in {id(b): b for b in merged["origin"].values()}.values():
        figures = bundle.meta.get("figures", {})
        for item in figures.get("pair_matrices", []):
            pairs.setdefault((item["protocol"], item["pair"], item["describer"]), (bundle, item))
        for item in figures.get("distance_matrices", []):
            matrices.setdefault((item["sequence"], item["adapter"]), (bundle, item))
        if route is None and figures.get("route_map"):
            route = (bundle, figures["route_map"])
    parts = []
    if pairs:
        parts.append("<h2>Distance matrices of the pairs</h2><p class='note'>Every database frame (rows) against "
                     "every query frame (columns) of each case of the ranked protocol, as the compare stage of "
                     "each algorithm gives them on the full images (darker is more similar; mean-pooled to at "
                     "most 400 x 400 cells); the white dots are the ground truth's match of each query.</p>"
                     "<div class='figures'>")
        for _, (bundle, item) in sorted(pairs.items()):
            caption = f"{item['pair']}, {item['label']}"
            parts.append(f"<figure><img src='{e(_copy(bundle, item['image'], out, folder='figures'))}' "
                         f"alt='{e('distance matrix of ' + caption)}'><figcaption>{e(caption)}</figcaption></figure>")
        parts.append("</div>")
    if matrices:
        parts.append("<h2>Distance matrices</h2><p class='note'>Loop closure: the distance between every two frames "
                     "of a sequence (one traversal, or traversals one after the other), darker is more similar; a "
                     "valley off the diagonal is a place seen again.</p><div class='figures'>")
        for (sequence, _), (bundle, item) in sorted(matrices.items()):
            caption = f"{sequence}, {item['label']}"
            parts.append(f"<figure><img src='{e(_copy(bundle, item['image'], out, folder='figures'))}' "
                         f"alt='{e('distance matrix of ' + caption)}'><figcaption>{e(caption)}</figcaption></figure>")
        parts.append("</div>")
    if route is not None:
        bundle, image = route
        parts += ["<h2>Route map</h2><p class='note'>The GPS logs overlaid; a track is broken where its log has a "
                  "gap of over 60 s. No position is invented.</p>",
                  f"<img class='route' src='{e(_copy(bundle, image, out, folder='figures'))}' "
                  "alt='GPS tracks of the traversals'>"]
    return parts


def _gallery_section(merged: dict, out: Path) -> list[str]:
    entries = [(bundle, item) for name, bundle in merged["origin"].items()
               for item in bundle.meta.get("gallery", []) if item["adapter"] == name]
    if not entries:
        return []
    parts = ["<h2>Example matches</h2><p class='note'>For some queries of the ranked protocol: the query, the "
             "database frame each adapter matched, and the true database frame (the middle one of the true "
             "matches). Green: correct, red: wrong.</p>", "<div class='gallery'>"]
    for bundle, item in entries:
        label = merged["adapters"][item["adapter"]]["label"]
        verdict = "correct" if item["correct"] else "wrong"
        images = "".join(f"<figure><img src='{e(_copy(bundle, name, out))}' alt='{e(role)}'>"
                         f"<figcaption>{e(role)}</figcaption></figure>"
                         for role, name in zip(("query", "matched", "true"), item["images"]))
        parts.append(f"<div class='match {verdict}'>{images}<p>{e(label)}, pair {e(item['pair'])}, query "
                     f"{item['query']}: {verdict}</p></div>")
    return parts + ["</div>"]


def _cost(merged: dict, adapter: str, key: str) -> float:
    """One adapter's measured cost (NaN where not measured) from the bundle it came from."""
    record = merged["origin"][adapter].meta.get("costs", {}).get("adapters", {}).get(adapter, {})
    value = record.get(key)
    return float("nan") if value is None else float(value)


def _fits(merged: dict, adapter: str) -> bool:
    """True when the adapter's cost record has a fit job (its describer learns from training data)."""
    record = merged["origin"][adapter].meta.get("costs", {}).get("adapters", {}).get(adapter, {})
    return bool(record.get("fit_jobs"))


def _machines(merged: dict, adapters: list[str]) -> dict[str, str]:
    """adapter -> a short key (m1, m2, ...) of the machine its costs were measured on ('' where none)."""
    keys, found = {}, {}
    for adapter in adapters:
        costs = merged["origin"][adapter].meta.get("costs")
        if costs is None:
            keys[adapter] = ""
            continue
        machine = costs["machine"]
        text = f"{machine.get('cpu', 'unknown')}, {machine.get('cores', '?')} cores"
        keys[adapter] = found.setdefault(text, f"m{len(found) + 1}")
    return keys


def _machine_legend(merged: dict, keys: dict[str, str]) -> str:
    names = {}
    for adapter, key in keys.items():
        if key:
            machine = merged["origin"][adapter].meta["costs"]["machine"]
            names[key] = f"{machine.get('cpu', 'unknown')}, {machine.get('cores', '?')} cores, {machine.get('platform', '')}"
    listed = "; ".join(f"{e(k)}: {e(v)}" for k, v in sorted(names.items()))
    return ("<p class='note'>Cost columns: time per query is the wall time of the adapter's match and tile jobs "
            "on the ranked protocol's pairs over the queries they answered (query frames x views); peak memory "
            "is the largest peak resident memory of one of those jobs; descriptor bytes is the size of the "
            "descriptor of one frame, where the adapter computes descriptors. Measured by the runs themselves "
            "on the machine named in 'cost machine'; compare costs only between rows of one machine. "
            + (f"Machines: {listed}." if listed else "No row has measured costs.") + "</p>")


def _pareto_front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The points no other point beats on both cost (lower) and accuracy (higher), by cost."""
    front, best = [], float("-inf")
    for cost, accuracy in sorted(points, key=lambda p: (p[0], -p[1])):
        if accuracy > best:
            front.append((cost, accuracy))
            best = accuracy
    return front


def _pareto_section(merged: dict, board: pd.DataFrame, out: Path, name: str, machines: dict[str, str]) -> list[str]:
    """AUC-PR (with its interval) against each measured cost, one labelled point per adapter."""
    from placebench.reporting.figures import plt

    heading = "<h2>Accuracy against cost</h2>"
    costs = [key for key in PARETO_COSTS if not board.empty
             and any(pd.notna(_cost(merged, a, key)) for a in board["adapter"])]
    if not costs:
        return [heading, "<p class='note'>No adapter of these results has measured costs, so there is no Pareto "
                         "picture.</p>"]
    markers = "osD^vP*X"
    fig, axes = plt.subplots(1, len(costs), figsize=(5.2 * len(costs), 4.2), squeeze=False)
    unmeasured = {}
    for ax, key in zip(axes.ravel(), costs):
        label, scale, _ = COST_COLUMNS[key]
        by_machine: dict[str, list] = {}
        for row in board.itertuples():
            value = _cost(merged, row.adapter, key) * scale
            if pd.isna(value):
                unmeasured.setdefault(row.label, []).append(label)
                continue
            accuracy, low, high = board.loc[row.Index, ["AUC-PR", "AUC-PR lo", "AUC-PR hi"]]
            machine = machines[row.adapter]
            by_machine.setdefault(machine, []).append((value, accuracy))
            marker = markers[(int(machine[1:]) - 1) % len(markers)]
            errors = None if pd.isna(low) else [[max(accuracy - low, 0)], [max(high - accuracy, 0)]]
            ax.errorbar([value], [accuracy], yerr=errors, fmt=marker, capsize=3, color="C0")
            ax.annotate(row.label, (value, accuracy), xytext=(4, 4), textcoords="offset points", fontsize=7)
        for machine, points in sorted(by_machine.items()):
            front = _pareto_front(points)
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="C1", alpha=0.6, lw=1,
                    label=f"Pareto front, {machine}")
        values = [p[0] for points in by_machine.values() for p in points]
        if values and min(values) > 0 and max(values) / min(values) > 20:
            ax.set_xscale("log")
        ax.set(xlabel=f"{label}, lower is cheaper", ylabel="AUC-PR", ylim=(0, 1.05))
        ax.grid(alpha=0.3)
        if by_machine:
            ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{merged['meta']['benchmark']['title']}: accuracy against cost")
    fig.tight_layout()
    with atomic_path(out / "pareto.png") as tmp:
        fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
    parts = [heading, f"<img src='pareto.png' alt='{e(f'AUC-PR against cost, {name}')}'>",
             "<p class='note'>One point per ranked adapter: its AUC-PR with the bootstrap interval against its cost as "
             "its own runs measured it (see the cost columns of the leaderboard), a marker per machine; the line "
             "joins the adapters no other adapter of that machine beats on both.</p>"]
    if unmeasured:
        parts.append("<p class='note'>Not measured, so not drawn: " + "; ".join(
            f"{e(label)} ({e(', '.join(what))})" for label, what in sorted(unmeasured.items())) + ".</p>")
    return parts


def _provenance_section(merged: dict) -> list[str]:
    parts = ["<h2>Provenance</h2>"]
    inputs = merged["meta"]["dataset"]["inputs"]
    parts.append("<h3>Inputs (SHA-256)</h3><ul>" + "".join(f"<li>{e(k)}: <code>{e(v)}</code></li>"
                                                             for k, v in sorted(inputs.items())) + "</ul>")
    bundles = {id(b): b for b in merged["origin"].values()}
    for bundle in bundles.values():
        prov = bundle.meta["provenance"]
        names = [merged["adapters"][a]["label"] for a, b in merged["origin"].items() if b is bundle]
        parts.append(f"<h3>Results of {e(', '.join(names))}</h3><ul>"
                     f"<li>commit <code>{e(prov['git_commit'])}</code></li>"
                     f"<li>machine: {e(json.dumps(prov['machine'], sort_keys=True))}</li>"
                     f"<li>packages: {e(', '.join(f'{k} {v}' for k, v in sorted(prov['packages'].items())))}</li>"
                     "</ul>")
    parts.append("<h3>Adapter parameters</h3><ul>" + "".join(
        f"<li>{e(spec['label'])}: <code>{e(json.dumps(spec['parameters'], sort_keys=True))}</code></li>"
        for _, spec in sorted(merged["adapters"].items())) + "</ul>")
    return parts


def _downloads(merged: dict, out: Path) -> list[str]:
    """The merged tables as Parquet and CSV (written by Arrow: numbers in full precision)."""
    import pyarrow as pa
    import pyarrow.csv
    import pyarrow.parquet as pq

    links = []
    for stem, table in (("metrics", merged["metrics"]), ("matches", merged["queries"]), ("curves", merged["curves"])):
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        with atomic_path(out / f"{stem}.parquet") as tmp:
            pq.write_table(arrow, tmp)
        with atomic_path(out / f"{stem}.csv") as tmp:
            pyarrow.csv.write_csv(arrow, tmp)
        links.append(f"<li>{stem}: <a href='{stem}.csv'>CSV</a>, <a href='{stem}.parquet'>Parquet</a></li>")
    return ["<h2>Raw results</h2><p class='note'>metrics: one row per protocol, pair, adapter and view; matches: "
            "one row per query with its matched database frame and outcome; curves: the precision-recall "
            "curves.</p><ul>", *links, "</ul>"]


class _Metric(Mapping):
    """The estimates (``part`` 0) or resampled values (``part`` 1) of every interval metric of one
    adapter and view, each computed when first asked for."""

    def __init__(self, intervals: "_LazyIntervals", key: tuple, part: int):
        self._intervals, self._key, self._part = intervals, key, part

    def __getitem__(self, metric: str):
        return self._intervals.metric(self._key, metric)[self._part]

    def __iter__(self):
        from placebench.reporting.report import INTERVAL_METRICS

        return iter(INTERVAL_METRICS)

    def __len__(self) -> int:
        from placebench.reporting.report import INTERVAL_METRICS

        return len(INTERVAL_METRICS)


def _lazy_intervals(queries: pd.DataFrame, *, settings):
    """:class:`placebench.reporting.report.Intervals` that resample only the metrics a page shows: every metric
    of the full images (the leaderboard's), only the one asked for of another view (recall@1 of a
    crop needs no resampled AUC-PR). Each case's resamples depend on the case alone, so every figure
    equals the one computed with all metrics at once."""
    from placebench.evaluation.stats import resampled
    from placebench.pipeline import outcomes_of_frame
    from placebench.protocols.views import FULL
    from placebench.reporting.report import INTERVAL_METRICS, Intervals

    class _LazyIntervals(Intervals):
        def metric(self, key: tuple, metric: str) -> tuple[float, object]:
            if (key, metric) not in self._cache:
                protocol, pairs, adapter, view = key
                runs = {f"{protocol}/{pair}": outcomes_of_frame(self._groups[(protocol, pair, adapter, view)])
                        for pair in pairs}
                wanted = INTERVAL_METRICS if view == FULL else {metric: INTERVAL_METRICS[metric]}
                estimate, values = resampled(runs, wanted, settings=self.settings)
                self._cache.update({(key, name): (estimate[name], values[name]) for name in wanted})
            return self._cache[(key, metric)]

        def resampled(self, protocol, pairs, adapter, view):
            key = (protocol, tuple(pairs), adapter, view)
            return _Metric(self, key, 0), _Metric(self, key, 1)

    return _LazyIntervals(queries, settings=settings)


def _crop_series(bench: dict) -> tuple:
    """The viewpoint test's crop-shift series of a bundle's benchmark (the default one unless it says)."""
    from placebench.protocols.views import View
    from placebench.reporting import report

    if "views" not in bench:
        return report.DEFAULT_CROPS
    return tuple(View(v["name"], tuple(v["db_columns"]), tuple(v["query_columns"]), v["shift"])
                 for v in bench["views"]["crop_series"])


def benchmark_page(name: str, merged: dict, out: Path) -> tuple[pd.DataFrame, dict]:
    """Write ``out/index.html`` for one benchmark and its files; return its leaderboard and labels."""
    from placebench.evaluation.stats import BootstrapSettings
    from placebench.reporting import report

    bench = merged["meta"]["benchmark"]
    protocol = bench["ranked_protocol"]
    metrics, curves, queries = merged["metrics"], merged["curves"], merged["queries"]
    adapters = list(merged["adapters"])
    settings = BootstrapSettings(**bench["statistics"])
    intervals = _lazy_intervals(queries, settings=settings)
    crop_series = _crop_series(bench)
    board, unranked = report.leaderboard(metrics, protocol=protocol, adapters=adapters, intervals=intervals,
                                         crops=crop_series)
    pairs = sorted(metrics[metrics["protocol"] == protocol]["pair"].unique())
    if not board.empty:
        board = report._with_next_rank(board, report.paired_comparisons(board, intervals, protocol=protocol,
                                                                        pairs=pairs))
    shown = board.copy()
    attrs = []
    machines = _machines(merged, list(board["adapter"])) if not board.empty else {}
    columns = dict(COST_COLUMNS)
    if not board.empty and any(_fits(merged, a) for a in board["adapter"]):
        columns.update(FIT_COST_COLUMNS)
    if not board.empty:
        for key, (label, scale, _) in columns.items():
            shown[label] = [_cost(merged, a, key) * scale for a in board["adapter"]]
        shown["cost machine"] = [machines[a] or NOT_MEASURED for a in board["adapter"]]
        shown.insert(1, "family", [merged["adapters"][a]["family"] for a in board["adapter"]])
        shown = shown.drop(columns=["adapter"]).rename(columns={"label": "adapter"})
        attrs = [{"data-family": merged["adapters"][a]["family"]} for a in board["adapter"]]
        regenerate = pd.DataFrame({
            "rank": board["rank"], "adapter": board["label"],
            "machine": [_machine(merged["origin"][a].meta["provenance"]["machine"]) for a in board["adapter"]],
            "command": [_regenerate(bench, a, pairs, commit=merged["origin"][a].meta["provenance"]["git_commit"],
                                    definition=merged["origin"][a].meta["provenance"].get("definition", ""))
                        for a in board["adapter"]]})
    else:
        regenerate = pd.DataFrame()
    families = sorted({spec["family"] for spec in merged["adapters"].values()})
    body = [f"<p>{e(p)}</p>" for p in bench["description"].strip().split("\n\n")]
    body.append(f"<p class='note'>Dataset {e(bench['dataset'])}; ranked protocol {e(protocol)} (pairs "
                f"{e(', '.join(pairs))}). Every number is defined in docs/metrics.md of placebench.</p>")
    body.append("<h2>Leaderboard</h2>")
    body.append("<p class='note'>Means over the pairs on the full images, ranked by AUC-PR; brackets are "
                f"{settings.level:.0%} block-bootstrap intervals over places; 'differs from next': paired "
                "bootstrap test of AUC-PR against the next rank, Holm-corrected. Click a column to sort by it.</p>")
    body.append("<label>Adapter family: <select class='family-filter' data-table='leaderboard'><option value=''>all"
                "</option>" + "".join(f"<option value='{e(f)}'>{e(f)}</option>" for f in families) + "</select></label>")
    cost_labels = [label for label, _, _ in columns.values()]
    body.append(_table(shown, table_id="leaderboard", sortable=True, row_attrs=attrs,
                       formats={label: form for label, _, form in columns.values()},
                       missing=dict.fromkeys(cost_labels, NOT_MEASURED)))
    if not board.empty:
        body.append(_machine_legend(merged, machines))
    if unranked:
        body.append("<p class='note'>Not ranked (viewpoint-test results missing): " + "; ".join(
            f"{e(merged['adapters'][a]['label'])}: {e(', '.join(v))}" for a, v in sorted(unranked.items())) + "</p>")
    if not regenerate.empty:
        body += ["<h3>Regenerating each row</h3><p class='note'>The commit and the command that recompute the row's "
                 "matches and tables, and the machine its results (and costs) come from.</p>",
                 _table(regenerate, table_id="regenerate")]
    crops = report.crop_shift_table(metrics, protocol=protocol, crops=crop_series)
    report._crop_figure(crops, path=out / "crop_shift.png", title=f"viewpoint test ({protocol})", crops=crop_series,
                        height=bench["frames"]["height"])
    body += ["<h2>Viewpoint test</h2>", "<img src='crop_shift.png' alt='recall@1 against the query crop shift'>",
             _table(report._per_view_table(metrics, protocol=protocol, pairs=pairs, intervals=intervals,
                                           crops=crop_series), sortable=True)]
    report._pr_figure(curves, protocol=protocol, path=out / "pr.png", title=f"precision-recall ({protocol})")
    body += ["<h2>Precision-recall</h2>", "<img src='pr.png' alt='precision against recall for every pair'>"]
    body += _pareto_section(merged, board, out, name, machines)
    body.append("<h2>Every pair</h2>")
    for protocol_name, spec in bench["protocols"].items():
        rows = metrics[(metrics["protocol"] == protocol_name) & (metrics["view"] == "full")]
        columns = [c for c in ("pair", "label", *report.MAIN_METRICS) if c in rows.columns]
        table = rows[columns].rename(columns={"label": "adapter", **report.METRIC_LABELS})
        body += [f"<h3>Protocol {e(protocol_name)} ({e(spec['kind'])})</h3>", _table(table, sortable=True)]
    labels = {a: spec["label"] for a, spec in merged["adapters"].items()}
    for experiment, spec in bench["experiments"].items():
        names = [a for a in (report.output_name(s) for s in spec["adapters"]) if a in merged["adapters"]]
        if not names:
            continue
        body += [f"<h2>Experiment: {e(spec['title'])}</h2>", f"<p>{e(spec.get('description', '').strip())}</p>",
                 _table(report.experiment_table(metrics, protocol=protocol, adapters=names, intervals=intervals,
                                                crops=crop_series))]
        if "claim" in spec:
            body.append(f"<p>{e(report.check_claim(spec['claim'], metrics, protocol=protocol, pairs=pairs, intervals=intervals, labels=labels))}</p>")
    body += _figures_section(merged, out)
    body += _frames_section(merged, out)
    body += _gallery_section(merged, out)
    body += _downloads(merged, out)
    body += _provenance_section(merged)
    write_text(_page(bench["title"], body, root="../"), out / "index.html")
    return board, labels


def build_site(bundles: list[str | Path], out: str | Path) -> None:
    """Build the site into the folder ``out`` from the bundle folders ``bundles`` (replaced whole, never partial).

    Raises
    ------
    InputError
        naming a bundle that is invalid or that cannot merge with the others of its benchmark.
    """
    out = Path(out)
    groups = merge_bundles([read_bundle(path) for path in bundles])
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        (staging / "site.css").write_text(CSS)
        (staging / "site.js").write_text(JS)
        write_text(_index(_pages(groups, staging)), staging / "index.html")
        if out.exists():
            old = out.with_name(f".{out.name}-old")
            shutil.rmtree(old, ignore_errors=True)
            out.rename(old)
            staging.rename(out)
            shutil.rmtree(old)
        else:
            staging.rename(out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _pages(groups: dict[str, list[Bundle]], staging: Path) -> dict:
    """Every benchmark's page in ``staging``: name -> (merged results, leaderboard, labels). Pages are
    independent, so two are built at a time where the machine has two cores, largest first."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    merged = {name: _merged(group) for name, group in groups.items()}
    for name in merged:
        (staging / name).mkdir()
    workers = min(len(merged), os.cpu_count() or 1, 2)
    if workers < 2:
        return {name: (m, *benchmark_page(name, m, staging / name)) for name, m in merged.items()}
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    largest_first = sorted(merged, key=lambda name: -len(merged[name]["queries"]))
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = {name: pool.submit(benchmark_page, name, merged[name], staging / name) for name in largest_first}
        return {name: (m, *futures[name].result()) for name, m in merged.items()}


def _index(boards: dict) -> str:
    from placebench.evaluation.stats import format_interval

    body = ["<p>Visual place recognition adapters on every benchmark of this site. Each benchmark's page has its "
            "leaderboard, figures, example matches, raw results and provenance.</p>", "<h2>Benchmarks</h2><ul>"]
    for name, (merged, _, _) in boards.items():
        bench = merged["meta"]["benchmark"]
        body.append(f"<li><a href='{e(name)}/index.html'>{e(bench['title'])}</a>: "
                    f"{e(_first_sentence(bench['description']))}</li>")
    body.append("</ul><h2>AUC-PR of every adapter on every benchmark</h2><p class='note'>Mean over the ranked "
                "protocol's pairs, full images, with its bootstrap interval; n/a: not run or not ranked there.</p>")
    labels = {}
    for merged, _, names in boards.values():
        labels.update(names)
    head = "<th class='text'>adapter</th>" + "".join(
        f"<th><a href='{e(n)}/index.html'>{e(m['meta']['benchmark']['title'])}</a></th>"
        for n, (m, _, _) in boards.items())
    rows = []
    for adapter, label in sorted(labels.items(), key=lambda item: item[1]):
        cells = []
        for name, (_, board, _) in boards.items():
            row = board[board["adapter"] == adapter] if not board.empty else board
            if row.empty:
                cells.append("<td data-v=''>n/a</td>")
                continue
            value = float(row["AUC-PR"].iloc[0])
            shown = format_interval(value, row["AUC-PR lo"].iloc[0], row["AUC-PR hi"].iloc[0], digits=3,
                                    interval_digits=2)
            cells.append(f"<td data-v='{value!r}'><a href='{e(name)}/index.html'>{e(shown)}</a></td>")
        rows.append(f"<tr><td class='text'>{e(label)}</td>{''.join(cells)}</tr>")
    body.append(f"<div class='scroll'><table id='matrix' class='sortable'><thead><tr>{head}</tr></thead>"
                f"<tbody>{''.join(rows)}</tbody></table></div>")
    return _page("placebench leaderboard", body)
