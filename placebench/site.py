"""The leaderboard site: static pages built from one or many results bundles.

``build_site(bundles, out)`` writes ``index.html`` (every benchmark, the adapters x benchmarks
matrix of AUC-PR with its interval) and a page per benchmark (sortable leaderboard filterable by
adapter family, viewpoint test, precision-recall curves, per-pair tables, experiments, sample
frames, example matches, raw results, provenance). Links are relative and nothing is loaded from
another host; every string from a definition, a label or a bundle is escaped.
"""

from __future__ import annotations

import html
import json
import shutil
import tempfile
from pathlib import Path

import pandas as pd

from placebench.atomic import atomic_path, write_text
from placebench.bundle import Bundle, merge_bundles, read_bundle
from placebench.site_assets import CSS, JS

#: Cost columns a metrics table may hold; the Pareto picture needs one of them.
COST_COLUMNS = {"encode_s_per_frame": "encode time per frame (s)", "descriptor_bytes": "descriptor bytes"}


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
           row_attrs: list[dict] | None = None, percent: bool = False) -> str:
    """An HTML table of ``table``: a column with ``<c> lo``/``<c> hi`` companions shows its interval;
    each numeric cell carries its value in ``data-v`` for sorting."""
    from placebench.stats import format_interval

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
                if f"{c} lo" in table.columns:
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
    from placebench.views import VIEWS

    protocol = bench["ranked_protocol"]
    pair_part = pairs[0] if len(pairs) == 1 else "{" + ",".join(pairs) + "}"
    view_part = "{" + ",".join(VIEWS) + "}"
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


def _copy(bundle: Bundle, name: str, out: Path) -> str:
    """Copy one of the bundle's images into the page's folder; the relative path to it."""
    target = out / "frames" / Path(name).name
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(bundle.path / name, target)
    return f"frames/{target.name}"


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


def _pareto_section(merged: dict, board: pd.DataFrame, out: Path, name: str) -> list[str]:
    from placebench.figures import plt

    metrics = merged["metrics"]
    costs = [c for c in COST_COLUMNS if c in metrics.columns]
    if not costs or board.empty:
        return ["<h2>Accuracy against cost</h2><p class='note'>These results have no cost columns (encode time "
                "per frame, descriptor bytes), so there is no Pareto picture.</p>"]
    full = metrics[(metrics["protocol"] == merged["meta"]["benchmark"]["ranked_protocol"]) & (metrics["view"] == "full")]
    fig, axes = plt.subplots(1, len(costs), figsize=(5 * len(costs), 3.8), squeeze=False)
    for ax, cost in zip(axes.ravel(), costs):
        for row in board.itertuples():
            value = full[full["adapter"] == row.adapter][cost].mean()
            accuracy = board.loc[row.Index, "AUC-PR"]
            ax.scatter([value], [accuracy])
            ax.annotate(row.label, (value, accuracy), fontsize=7)
        ax.set(xlabel=COST_COLUMNS[cost], ylabel="AUC-PR")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(out / "pareto.png") as tmp:
        fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)
    machines = {n: b.meta["provenance"]["machine"].get("processor", "") for n, b in merged["origin"].items()}
    return ["<h2>Accuracy against cost</h2>", f"<img src='pareto.png' alt='AUC-PR against cost, {e(name)}'>",
            "<p class='note'>Costs were measured on each result's own machine: "
            + "; ".join(f"{e(merged['adapters'][a]['label'])}: {e(m)}" for a, m in sorted(machines.items())) + "</p>"]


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
    links = []
    for stem, table in (("metrics", merged["metrics"]), ("matches", merged["queries"]), ("curves", merged["curves"])):
        with atomic_path(out / f"{stem}.parquet") as tmp:
            table.to_parquet(tmp, index=False)
        with atomic_path(out / f"{stem}.csv") as tmp:
            table.to_csv(tmp, index=False, float_format="%.6g")
        links.append(f"<li>{stem}: <a href='{stem}.csv'>CSV</a>, <a href='{stem}.parquet'>Parquet</a></li>")
    return ["<h2>Raw results</h2><p class='note'>metrics: one row per protocol, pair, adapter and view; matches: "
            "one row per query with its matched database frame and outcome; curves: the precision-recall "
            "curves.</p><ul>", *links, "</ul>"]


def benchmark_page(name: str, merged: dict, out: Path) -> tuple[pd.DataFrame, dict]:
    """Write ``out/index.html`` for one benchmark and its files; return its leaderboard and labels."""
    from placebench import report
    from placebench.stats import BootstrapSettings

    bench = merged["meta"]["benchmark"]
    protocol = bench["ranked_protocol"]
    metrics, curves, queries = merged["metrics"], merged["curves"], merged["queries"]
    adapters = list(merged["adapters"])
    settings = BootstrapSettings(**bench["statistics"])
    intervals = report.Intervals(queries, settings=settings)
    board, unranked = report.leaderboard(metrics, protocol=protocol, adapters=adapters, intervals=intervals)
    pairs = sorted(metrics[metrics["protocol"] == protocol]["pair"].unique())
    if not board.empty:
        board = report._with_next_rank(board, report.paired_comparisons(board, intervals, protocol=protocol,
                                                                        pairs=pairs))
    shown = board.copy()
    attrs = []
    if not board.empty:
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
    body.append(_table(shown, table_id="leaderboard", sortable=True, row_attrs=attrs))
    if unranked:
        body.append("<p class='note'>Not ranked (viewpoint-test results missing): " + "; ".join(
            f"{e(merged['adapters'][a]['label'])}: {e(', '.join(v))}" for a, v in sorted(unranked.items())) + "</p>")
    if not regenerate.empty:
        body += ["<h3>Regenerating each row</h3><p class='note'>The commit and the command that recompute the row's "
                 "matches and tables, and the machine its results (and costs) come from.</p>",
                 _table(regenerate, table_id="regenerate")]
    crops = report.crop_shift_table(metrics, protocol=protocol)
    report._crop_figure(crops, path=out / "crop_shift.png", title=f"viewpoint test ({protocol})")
    body += ["<h2>Viewpoint test</h2>", "<img src='crop_shift.png' alt='recall@1 against the query crop shift'>",
             _table(report._per_view_table(metrics, protocol=protocol, pairs=pairs, intervals=intervals),
                    sortable=True)]
    report._pr_figure(curves, protocol=protocol, path=out / "pr.png", title=f"precision-recall ({protocol})")
    body += ["<h2>Precision-recall</h2>", "<img src='pr.png' alt='precision against recall for every pair'>"]
    body += _pareto_section(merged, board, out, name)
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
                 _table(report.experiment_table(metrics, protocol=protocol, adapters=names, intervals=intervals))]
        if "claim" in spec:
            body.append(f"<p>{e(report.check_claim(spec['claim'], metrics, protocol=protocol, pairs=pairs, intervals=intervals, labels=labels))}</p>")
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
        boards = {}
        for name, group in groups.items():
            merged = _merged(group)
            page = staging / name
            page.mkdir()
            boards[name] = (merged, *benchmark_page(name, merged, page))
        write_text(_index(boards), staging / "index.html")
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


def _index(boards: dict) -> str:
    from placebench.stats import format_interval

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
